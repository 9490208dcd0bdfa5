"""One grasping episode: perceive, plan, pick (one object or each in turn, re-perceiving after
every pick), judge each attempt in physics, and record it all.

Success: the object ends at least 10 cm above its resting height, touching both
fingers, after being held for 2 s of simulated time after the lift.
"""

from __future__ import annotations

import functools
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from grasp_demo.control.controller import (
    ArmController,
    ControlFailure,
    ControllerConfig,
    collision_geoms,
)
from grasp_demo.control.live_viewer import LiveViewer
from grasp_demo.episodes import second_look
from grasp_demo.episodes.clutter_removal import remove_clutter
from grasp_demo.episodes.pose_sources import Masks, PoseResult, PoseSource, observed_points
from grasp_demo.episodes.records import EpisodeResult, PickRecord, TableView
from grasp_demo.episodes.resources import Resources
from grasp_demo.episodes.second_look import MEAN_MARGIN, SecondLookConfig
from grasp_demo.hands import HANDS, make_hand
from grasp_demo.planning import ambiguity, pick_order, unexplained
from grasp_demo.planning.ambiguity import AmbiguityConfig
from grasp_demo.planning.experience import load_experience
from grasp_demo.planning.grasps import GraspSet
from grasp_demo.planning.planner import GraspPlanner, Obstacle, PlannerConfig, candidates_in_world
from grasp_demo.recording import Recorder, RecordingOptions
from perception.geometry import metrics
from perception.verification import multiview
from perception.verification.score import Observation
from scenes import build_scene
from scenes.placement_rules import CLUTTER
from scenes.profiling import phase
from scenes.robot import names
from scenes.scene import Scene
from scenes.ycb_table import TABLE_GEOM, TABLE_X, TABLE_Y

DROP_POSITION = np.array([0.25, -0.68, 1.05])  # beside the table: a dropped object leaves the scene
# The planner's name for what the depth image shows that no detection explains
UNEXPLAINED = "unexplained points"
BIN_DEPTH = -3.0  # metres: the bin of clutter removal lies under the floor, out of every view


@dataclass(frozen=True)
class EpisodeConfig:
    scene: str = "ycb_table"
    seed: int = 0
    n_objects: int = 5
    # drop | upright | pile | packed (scenes.placements); pile and packed are cleared by the
    # clutter-removal protocol (grasp_demo.episodes.clutter_removal)
    placement: str = "drop"
    target: str = "all"  # an object's name, or "all"
    pose_source: str = "oracle"
    masks: str = "oracle"
    robot: str = "embedded"
    # franka | suction: what the Panda's flange carries; "franka+suction": the hand first, then
    # a tool change to the cup for the objects the hand left on the table (either order)
    hand: str = "franka"
    hand_camera: bool = True  # the RGB-D camera on the flange (scenes.robot.hand_camera)
    sleep: bool = True  # objects at rest sleep in the physics (scenes.ycb_table.YcbTableConfig)
    models: Path | None = None
    checkpoint: Path | None = None
    refiner: Path | None = None
    refine_iterations: int = 2
    segmentation: Path | None = None  # segmentation checkpoint (default: the shipped weights)
    record: RecordingOptions | Path | None = None  # a Path: an .rrd file
    viewer: bool = False  # MuJoCo's passive viewer beside the episode (needs a display)
    success_height: float = 0.10
    hold_time: float = 2.0
    max_attempts: int = 3  # per object: after a failed attempt, perceive again, try the next plan
    # Where a target's verified pose is ambiguous, look again with the hand camera from the view
    # that tells the rival poses apart, and verify against both views
    # (grasp_demo.episodes.second_look).
    second_look: bool = False
    # A verified pose source starts each object's verification from its last one (the same
    # camera), searching in full only where the object looks moved (perception's `priors`).
    frame_priors: bool = True
    # The candidates' chance to hold from earlier trials ranks them beside their scores
    # (grasp_demo.planning.experience): "default" the shipped trials, a file of one's own, or
    # "none" (by score alone, as every row measured before commit 94da764).
    grasp_experience: str = "default"
    ambiguity: AmbiguityConfig = field(default_factory=AmbiguityConfig)
    look: SecondLookConfig = field(default_factory=SecondLookConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)

    def plain(self) -> dict:
        """The configuration as an episode's summary records it (JSON values; the controller's,
        planner's, ambiguity's and second look's settings left out, but for the second look's
        number of views, and its margin where one is set)."""
        plain = {
            k: _plain(v)
            for k, v in asdict(self).items()
            if k not in ("controller", "planner", "ambiguity", "look", "grasp_experience")
        }
        # Journals from before the experience hold none: they are a "none" evaluation's.
        if self.grasp_experience != "none":
            plain["grasp_experience"] = self.grasp_experience
        if self.second_look:
            plain["looks"] = self.look.looks
            # Journals of the earlier default (the one view's margin for any number of views)
            # hold no margin: they are another evaluation's.
            plain["look_margin"] = MEAN_MARGIN if self.look.margin is None else self.look.margin
        return plain


def parse_hands(hand: str) -> list[str]:
    """ "franka", "suction", or several joined by "+" (tool changes, in that order)."""
    hands = hand.split("+")
    unknown = [h for h in hands if h not in HANDS]
    if unknown or len(set(hands)) != len(hands):
        raise ValueError(
            f"unknown hand {hand!r}; choose {', '.join(HANDS)}, or both joined by '+' "
            "(franka+suction: a tool change to the cup for what the hand left)"
        )
    return hands


def _after(earlier: PickRecord | None, later: PickRecord) -> PickRecord:
    """An object's record once another hand has had its turn: the later one, with the
    earlier hand's attempts counted and its outcomes kept."""
    if earlier is None:
        return later
    if later.outcome == "left the table":
        later.attempts = 0
    if earlier.outcome in ("success", "failed"):  # else the later hand made the first attempt
        later.first_attempt = earlier.first_attempt or earlier.outcome
    later.attempts += earlier.attempts if earlier.outcome in ("success", "failed") else 0
    later.earlier = (
        earlier.earlier + [f"{earlier.hand}: {earlier.outcome}: {earlier.reason}"] + later.earlier
    )
    later.earlier_grasps = earlier.earlier_grasps + [earlier.grasp] + later.earlier_grasps
    later.seconds += earlier.seconds
    later.sim_seconds += earlier.sim_seconds
    return later


def _plain(value):
    """A configuration value as JSON has it (paths as strings, nested options as dicts)."""
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


class Episode:
    def __init__(
        self, config: EpisodeConfig, scene: Scene | None = None, resources: Resources | None = None
    ):
        """`resources`: networks and verification kept from earlier episodes in this process
        (an evaluation's worker); without them the episode loads its own."""
        self.cfg = config
        self.hands = parse_hands(config.hand)
        # pile and packed: cleared by the clutter-removal protocol, from what the camera sees
        self.clutter = config.placement in CLUTTER and config.target == "all"
        if scene is not None and scene.hand != self.hands[0]:
            raise ValueError(f"the scene carries the {scene.hand} hand, not {self.hands[0]}")
        self.scene = scene or build_scene(
            config.scene,
            seed=config.seed,
            models=config.models,
            n_objects=config.n_objects,
            robot=config.robot,
            hand=self.hands[0],
            hand_camera=config.hand_camera,
            placement=config.placement,
            sleep=config.sleep,
        )
        if config.target != "all":
            self.scene.object(config.target)  # fails early, naming what the scene holds
        m, d = self.scene.model, self.scene.data
        self.viewer = LiveViewer(m, d) if config.viewer else None
        self.recorder = Recorder(config.record)
        self.experience = load_experience(config.grasp_experience)
        self._attach(self.hands[0])
        if config.target == "all":
            self._prefetch_grasps()
        source = (config.pose_source, self.scene, config.checkpoint, config.refiner)
        source += (config.refine_iterations,)
        masks = (config.masks, config.segmentation, config.models)
        if resources is None:
            self.pose_source = PoseSource(*source, frame_priors=config.frame_priors)
            self.masks = Masks(*masks)
        else:
            self.pose_source = resources.pose_source(*source, config.models, config.frame_priors)
            self.masks = resources.masks(*masks)
        self.home = self.ctl.tcp_pose()
        self._current: str | None = None
        self._binned: list[str] = []  # clutter removal: the objects picked, out of the world
        self._rest_z = 0.0  # the current target's height at rest, for the recorded lift
        self.recorder.world(m, d, {o.name: (o.obj_id, o.model) for o in self.scene.objects})
        self.recorder.set_time(d.time)
        self.recorder.robot_poses(d)
        self.recorder.object_poses(
            {o.name: self.scene.object_pose(o.name) for o in self.scene.objects}
        )
        if self.recorder.enabled and names.HAND_CAMERA in self.scene.other_cameras:
            # Its view at the start; later only where it looks again (a render per pick would
            # cost a tenth of a pick's time).
            self.recorder.hand_camera(self.scene.render(camera=names.HAND_CAMERA))

    def _attach(self, hand: str) -> None:
        """The controller, hand and planner for the scene's robot as it is now."""
        m, d = self.scene.model, self.scene.data
        self.ctl = ArmController(m, d, self.cfg.controller, on_tick=self._on_tick)
        self.hand = make_hand(hand)
        self._grasp_sets: dict[str, GraspSet] = {}  # this hand's, by object name
        self.planner = GraspPlanner(m, self.scene.table_top_z, self.cfg.planner, self.hand)

    def _prefetch_grasps(self) -> None:
        """Every object's grasp candidates for the hand now on the flange, side by side: read
        from the disk cache, or on a fresh machine computed in threads (the search is numpy
        work that releases the GIL; each object's set is the same either way)."""
        models = [o.model for o in self.scene.objects]
        with phase("grasp candidates"):
            with ThreadPoolExecutor(min(len(models), os.cpu_count() or 1)) as pool:
                sets = pool.map(self.hand.grasps, models)
                for model, grasps in zip(models, sets, strict=True):
                    self._grasp_sets[model.name] = self._weighed(model, grasps)

    def _grasps(self, model) -> GraspSet:
        """The hand's candidates for `model`, read (or computed) once per hand and kept."""
        if model.name not in self._grasp_sets:
            self._grasp_sets[model.name] = self._weighed(model, self.hand.grasps(model))
        return self._grasp_sets[model.name]

    def _weighed(self, model, grasps: GraspSet) -> GraspSet:
        """`grasps` with each candidate's chance to hold, where the experience knows them."""
        return self.experience.weigh(self.hand.name, model.name, grasps)

    def change_hand(self, hand: str) -> None:
        """A tool change at home: the same world, in its state now, with `hand` on the flange."""
        self.ctl.move_joints(names.HOME_ARM_QPOS)
        old = self.scene
        self.scene = old.with_hand(hand)
        old.close()
        for k, name in enumerate(self._binned):  # the new model's bodies float and collide again
            self._park(name, k)
        self._attach(hand)
        self._prefetch_grasps()
        self.recorder.robot_change(self.scene.model)
        if self.viewer is not None:
            self.viewer.close()
            self.viewer = LiveViewer(self.scene.model, self.scene.data)

    def put_in_bin(self, name: str) -> None:
        """A picked object goes into the bin: out of the world, as clutter removal puts what it
        took where it cannot fall back onto the table (the drop beside the table may land on
        its edge)."""
        self._binned.append(name)
        self._park(name, len(self._binned) - 1)

    def _park(self, name: str, k: int) -> None:
        """`name` held under the floor (which hides it from every camera), colliding with
        nothing, its weight carried, at the k-th spot."""
        m, d = self.scene.model, self.scene.data
        obj = self.scene.object(name)
        body = m.body(obj.names.body).id
        geoms = m.geom_bodyid == body
        m.geom_contype[geoms] = 0
        m.geom_conaffinity[geoms] = 0
        m.body_gravcomp[body] = 1.0
        joint = d.joint(obj.names.joint)
        joint.qpos[:] = [-2.0, -2.0 + 0.5 * k, BIN_DEPTH, 1.0, 0.0, 0.0, 0.0]
        joint.qvel[:] = 0.0
        mujoco.mj_forward(m, d)

    def _on_tick(self, data: mujoco.MjData) -> None:
        if self.viewer is not None:
            self.viewer.sync()
        if not self.recorder.enabled:
            return
        objects = self.scene.objects
        lifts = {}
        if self._current is not None:
            z = data.body(self.scene.object(self._current).names.body).xpos[2]
            lifts[self._current] = z - self._rest_z
        self.recorder.tick(
            data,
            lambda: {o.name: self.scene.object_pose(o.name) for o in objects},
            self.ctl.finger_opening(),
            lifts,
        )

    def _obstacle_geoms(self, exclude: str | None) -> list[int]:
        m = self.scene.model
        geoms = [m.geom(TABLE_GEOM).id]
        for o in self.scene.objects:
            if o.name != exclude and self._in_workspace(o.name):
                geoms += collision_geoms(m, (o.names.body,))
        return geoms

    def _in_workspace(self, name: str) -> bool:
        """On the table (or above it), and not in the hand: an object the hand carries moves with
        it, so it is neither a pick target nor an obstacle to the hand."""
        above = self.scene.object_pose(name)[2, 3] > self.scene.table_top_z - 0.05
        return above and not self._in_hand(name)

    def _in_hand(self, name: str) -> bool:
        body = self.scene.object(name).names.body
        return self.hand.in_contact(self.scene.model, self.scene.data, body)

    def _order(self) -> list[str]:
        if self.cfg.target != "all":
            return [self.cfg.target]
        # Top of any pile first, so that lifting one object does not drag another.
        return sorted(
            (o.name for o in self.scene.objects), key=lambda n: -self.scene.object_pose(n)[2, 3]
        )

    def _perceive(self, frame) -> tuple[dict, PoseResult, dict[str, str]]:
        """Every detection's observed points in the world, the pose source's estimates of the
        objects on the table, and why objects seen too little were not perceived."""
        found, unseen = self.masks(frame)
        self._masks = found
        in_scene = {o.name for o in self.scene.objects}
        c2w = frame.camera_to_world
        world = {
            k: observed_points(frame, v) @ c2w[:3, :3].T + c2w[:3, 3] for k, v in found.items()
        }
        if self.clutter:  # what is on the table, as the camera sees it: no simulator state
            table = (self.scene.table_top_z, TABLE_X, TABLE_Y)
            on = {k for k, pts in world.items() if pick_order.on_the_table(pts, *table)}
        else:
            on = {k for k in found if k in in_scene and self._in_workspace(k)}
        # A learned mask may name an object that is not on the table (a false detection, or in
        # clutter one this episode already put in the bin: a neighbour taken for it): it is no
        # pick target, but what it covers is still something for the hand to avoid.
        masks = {k: v for k, v in found.items() if k in in_scene and k in on}
        masks = {k: v for k, v in masks.items() if k not in self._binned}
        observed = {
            k: pts
            for k, pts in world.items()
            if k in masks or k not in in_scene or (k in self._binned and k in on)
        }
        for k, pts in observed.items():
            self.recorder.observed(k, pts)
        return observed, self.pose_source.estimate(frame, masks), unseen

    def _posed_points(self, name: str, pose: np.ndarray) -> np.ndarray:
        """(K, 3) world: the object's model points at `pose` (4x4, its estimate)."""
        return metrics.transform(self.scene.object(name).model.points, pose[:3, :3], pose[:3, 3])

    def _unexplained(self, frame, poses: dict[str, np.ndarray]) -> np.ndarray:
        """The points over the table that no mask of this frame claims and no estimated model
        lies near: an obstacle for the planner, though it has no name."""
        in_scene = {o.name for o in self.scene.objects}
        with phase("unexplained points"):
            models = [self._posed_points(k, T) for k, T in poses.items() if k in in_scene]
            return unexplained.in_frame(
                frame, self._masks.values(), models, self.scene.table_top_z, TABLE_X, TABLE_Y
            )

    def _obstacles(self, name: str, observed: dict, poses: dict) -> list[Obstacle]:
        """Other objects: whole models where their poses are known (the hidden side matters to
        fingers that reach around), with what the camera saw of them where the estimate does
        not lie (a pose that is off: the fingers meet the real object); else what the camera
        saw of them."""
        in_scene = {o.name for o in self.scene.objects}
        target = None
        if name in poses and name in in_scene:
            target = self._posed_points(name, poses[name])
        obstacles = []
        for k, pts in observed.items():
            if k == name:
                continue
            pose, body = poses.get(k), None
            if pose is not None and k in in_scene:
                model = self._posed_points(k, pose)
                pts = unexplained.posed_neighbour(np.asarray(pts), model, target)
                body = self.scene.object(k).names.body
            if len(pts):
                obstacles.append(Obstacle(k, pts, body, pose if body else None))
        return obstacles

    def _score(self, record: PickRecord, obj, est: np.ndarray, true: np.ndarray) -> None:
        sym = obj.model.info.symmetric
        record.pose_error = metrics.add_or_adds(
            est[:3, :3], est[:3, 3], true[:3, :3], true[:3, 3], obj.model.points, sym
        )
        record.translation_error = metrics.translation_error(est[:3, 3], true[:3, 3])
        record.rotation_error_deg = metrics.rotation_error_deg(est[:3, :3], true[:3, :3])

    def view(self) -> TableView:
        """Render the fixed camera and perceive every object in it (recorded)."""
        self.recorder.set_time(self.scene.data.time)
        frame = self.scene.render()
        self.recorder.camera(frame)
        observed, result, unseen = self._perceive(frame)
        self.recorder.estimates(result.poses, result.verification, frame)
        left = self._unexplained(frame, result.poses)
        self.recorder.unexplained(left)
        return TableView(frame, observed, result, unseen, left)

    def pick(
        self, name: str, exclude: frozenset[int] = frozenset(), view: TableView | None = None
    ) -> PickRecord:
        """One attempt: perceive (or take `view`, perceived since the last motion), plan
        (leaving out the candidates in `exclude`), execute."""
        start, sim0 = time.perf_counter(), self.scene.data.time
        obj = self.scene.object(name)
        view = view or self.view()
        frame, observed, result, unseen = view.frame, view.observed, view.result, view.unseen
        true = self.scene.object_pose(name)
        est = result.poses.get(name)
        why = result.skipped.get(name) or unseen.get(name) or "not found in the image"
        record = PickRecord(name, "not perceived", why)
        if est is None:
            return self._finish(record, start, sim0)
        if self.cfg.second_look and result.confident.get(name) is False:
            self._second_look(record, obj, frame, result)
            est = result.poses[name]
        self._score(record, obj, est, true)
        if name in result.verification:
            record.score = float(result.verification[name].score)
            record.margin = _finite(result.verification[name].margin)
            record.confident = bool(result.confident[name])
            record.explains = bool(result.verification[name].explains)
            record.from_prior = bool(result.verification[name].from_prior)
            record.from_network = bool(result.verification[name].from_network)
            record.widened = bool(result.verification[name].widened)
        grasps = self._grasps(obj.model)
        obstacles = self._obstacles(name, observed, result.poses)
        if len(view.unexplained):
            obstacles.append(Obstacle(UNEXPLAINED, view.unexplained))
        allowed = None
        if result.confident.get(name) is False:
            others = ambiguity.rivals(
                result.verification[name],
                frame.camera_to_world,
                obj.model.points,
                self.cfg.ambiguity,
            )
            allowed = functools.partial(
                ambiguity.robust, grasps, est, others, self.cfg.ambiguity, self.hand.axisymmetric
            )
            record.rivals = len(others)
        plan, why = self.planner.plan(
            grasps,
            est,
            obstacles,
            self.scene.data.qpos.copy(),
            exclude=exclude,
            allowed=allowed,
            obj=obj.model,
            body=obj.names.body,
        )
        self.recorder.grasps(
            name,
            candidates_in_world(grasps, est, self.hand.axisymmetric)
            if grasps.feasible
            else np.zeros((0, 4, 4)),
            None if plan is None else plan.grasp,
        )
        if plan is None:
            record.outcome, record.reason = "no grasp", why
            return self._finish(record, start, sim0)
        record.grasp = plan.index
        record.twist = float(self.hand.twist(plan.grasp[None], obj.model, est)[0])
        self._execute(record, obj, plan)
        return self._finish(record, start, sim0)

    def _second_look(self, record: PickRecord, obj, frame, result: PoseResult) -> None:
        """Look at the target again from the view that tells its rival poses apart, and verify
        against both views; `result` then holds the new pose, verification and confidence."""
        start, name = time.perf_counter(), obj.name
        with phase("second look"):
            c2w = frame.camera_to_world
            v = result.verification[name]
            rivals = ambiguity.rivals(v, c2w, obj.model.points, self.cfg.ambiguity)
            record.rivals_before_look = len(rivals)
            record.look, record.views = self._look(
                obj, frame, result, [result.poses[name], *rivals]
            )
        record.look_seconds = time.perf_counter() - start

    def _look(self, obj, frame, result: PoseResult, poses: list[np.ndarray]) -> tuple[str, int]:
        """Up to `looks` views of the hand camera, each against the rivals the views before
        left, until the pose is confident; what they found, and the views verified against."""
        name, verifier = obj.name, self.pose_source.verifier.model(obj.name)
        if len(poses) < 2:
            return "no rival pose to tell apart", 1
        placed = [(self.scene.object(k).names.body, T) for k, T in result.poses.items()]
        # The mount: where the TCP must be for the hand camera to be at a view.
        camera_to_tcp = (
            np.linalg.inv(self.scene.camera_pose(names.HAND_CAMERA)) @ self.ctl.tcp_pose()
        )
        intrinsics = self.scene.intrinsics_of(names.HAND_CAMERA)
        before = self.scene.data.qpos[self.ctl.arm_qpos].copy()
        fixed = Observation.from_frame(frame.rgb, frame.depth, self._masks[name], frame.K)
        views, found, moved = [multiview.View(fixed, frame.camera_to_world)], [], False
        for _ in range(self.cfg.look.looks):
            view = second_look.choose_view(
                verifier.model,
                poses,
                intrinsics,
                lambda cam: self._reach_view(cam @ camera_to_tcp, placed),
                self.cfg.look,
                taken=[v.camera_to_world for v in views[1:]],
            )
            if view is None:
                found.append("no reachable view tells the poses apart")
                break
            self.ctl.move_joints(view.q[self.ctl.arm_qpos])
            moved = True
            seen = self.scene.render(camera=names.HAND_CAMERA)
            self.recorder.hand_camera(seen)
            if self.masks.kind == "oracle":
                mask = self.masks(seen)[0].get(name)
            else:  # the network does not serve the close-up: the poses in the running say where
                mask = second_look.pose_mask(verifier.model, poses, seen)
            if mask is None or mask.sum() < 50:
                found.append("the hand camera did not see it")
                break
            seen_obs = Observation.from_frame(seen.rgb, seen.depth, mask, seen.K)
            views.append(multiview.View(seen_obs, seen.camera_to_world))
            found.append(f"a view {view.disagreement:.2f} apart")
            verified = multiview.verify_views(verifier, views, poses, margin=self.cfg.look.margin)
            result.verification[name] = verified
            result.confident[name] = verified.confident
            result.poses[name] = multiview.world_pose(verified.R, verified.t, frame.camera_to_world)
            rivals = ambiguity.rivals(
                verified, frame.camera_to_world, obj.model.points, self.cfg.ambiguity
            )
            if verified.confident or not rivals:
                break
            poses = [result.poses[name], *rivals]
        # Back to where the arm was: the grasps are planned from there, as without the look
        # (from the view, the IK found fewer of them reachable).
        if moved:
            self.ctl.move_joints(before)
        if len(views) == 1:
            return found[0], 1
        return "looked from " + ", then ".join(found), len(views)

    def _reach_view(self, target: np.ndarray, placed) -> np.ndarray | None:
        """The configuration that puts the TCP at `target` (where the hand camera sees from the
        view), clear of the table and of the objects at their estimated poses; None if none."""
        q = self.planner.reachable(self.scene.data.qpos.copy(), target)
        if q is None or not self.planner.clear_of_table(q):
            return None
        return q if self.planner.clear_of_objects(q, self.planner.hand_geoms, placed) else None

    def pick_with_retries(self, name: str) -> PickRecord:
        """Attempts until one succeeds, the object leaves the table, no other plan is left, or
        `max_attempts` were made; the record of the last attempt that was made, with counts."""
        tried: set[int] = set()
        record = None
        for attempt in range(1, self.cfg.max_attempts + 1):
            this = self.pick(name, exclude=frozenset(tried))
            if record is not None and this.outcome in ("no grasp", "not perceived"):
                record.reason += f"; attempt {attempt}: {this.outcome} ({this.reason})"
                record.seconds += this.seconds
                record.sim_seconds += this.sim_seconds
                return record
            if record is not None:
                this.seconds += record.seconds
                this.sim_seconds += record.sim_seconds
                this.earlier = record.earlier + [f"{record.outcome}: {record.reason}"]
                this.earlier_grasps = record.earlier_grasps + [record.grasp]
            this.attempts, this.first_attempt = (
                attempt,
                record.first_attempt if record else this.outcome,
            )
            record = this
            if this.outcome != "failed" or not self._in_workspace(name):
                return record
            tried.add(this.grasp)
        return record

    def _execute(self, record: PickRecord, obj, plan) -> None:
        """Approach, close, lift and hold; the outcome and its reason go into `record`."""
        m, d, name = self.scene.model, self.scene.data, record.object
        self._current = name
        z_rest = self._rest_z = d.body(obj.names.body).xpos[2]
        others = {o.name: d.body(o.names.body).xpos[2] for o in self.scene.objects if o is not obj}
        phase = "to the pre-grasp"
        try:
            self.ctl.avoid(self._obstacle_geoms(exclude=None))
            self.ctl.move_to(plan.pregrasp)
            # The planner checked the fingertips' clearance above the table; on the way in the
            # IK keeps away from the other objects only, or it would stop short of low grasps.
            phase = "to the grasp"
            self.ctl.avoid(self._obstacle_geoms(exclude=name)[1:])
            try:
                self.ctl.move_to(plan.grasp, speed=0.1)
            except ControlFailure:
                if not (self.hand.stops_on_contact and self._in_hand(name)):
                    raise
            phase = "closing" if self.hand.name == "franka" else "sealing"
            self.hand.take(self.ctl, obj.names.body)
            phase = "lifting"
            self.ctl.avoid([])
            self.ctl.move_to(plan.lift, speed=0.15)
            self.ctl.hold(self.cfg.hold_time)
            record.lift = float(d.body(obj.names.body).xpos[2] - z_rest)
            held = self.hand.holds(m, d, obj.names.body)
            # in clutter, a neighbour carried up with the target (half the success height):
            # the pick failed, whatever the target did
            along = [
                k
                for k, z in others.items()
                if self.clutter
                and d.body(self.scene.object(k).names.body).xpos[2] - z
                > self.cfg.success_height / 2
            ]
            if along:
                record.outcome = "failed"
                record.reason = f"lifted two objects (with {', '.join(along)})"
            elif record.lift >= self.cfg.success_height and held:
                record.outcome, record.reason = "success", f"lifted {record.lift * 100:.1f} cm"
            else:
                record.outcome = "failed"
                record.reason = (
                    "the object slipped out of the hand"
                    if not held
                    else f"lifted only {record.lift * 100:.1f} cm"
                )
            self._clear_hand(record.outcome == "success")
        except ControlFailure as exc:
            record.outcome, record.reason = "failed", f"{phase}: {exc}"
            self._recover()
        self._current = None

    def _clear_hand(self, holding: bool) -> None:
        """Drop what the hand holds beside the table, then return home."""
        if holding:
            self._to_drop()
        self.hand.release(self.ctl)
        self._shake_off()
        self.ctl.move_joints(names.HOME_ARM_QPOS)

    def _to_drop(self) -> None:
        drop = self.home.copy()
        drop[:3, 3] = DROP_POSITION
        self.ctl.avoid([])
        try:
            self.ctl.move_to(drop)
        except ControlFailure:
            pass  # where the arm stopped is beside the table or above it; the shake follows

    def _shake_off(self) -> None:
        """An object still touching the open hand (wedged between the fingers after a failed
        attempt) is carried beside the table and shaken off by turning the wrist: left in the
        hand, it would be in every later approach's way."""
        held = [o.name for o in self.scene.objects if self._in_hand(o.name)]
        if not held:
            return
        self._to_drop()
        q = self.scene.data.qpos[self.ctl.arm_qpos].copy()
        for turn in (np.pi / 2, -np.pi / 2, 0.0):
            wrist = q.copy()
            wrist[6] = np.clip(q[6] + turn, -2.8, 2.8)
            self.ctl.move_joints(wrist, speed=2.0)
            if not any(self._in_hand(n) for n in held):
                return

    def _recover(self) -> None:
        """After a failure: let go, back off along the approach if the arm can, and go home."""
        self.hand.release(self.ctl)
        try:
            back = self.ctl.tcp_pose()
            back[:3, 3] -= 0.08 * back[:3, 2]
            self.ctl.avoid([])
            self.ctl.move_to(back)
        except ControlFailure:
            pass  # the joint-space move home below needs no IK
        self._shake_off()
        self.ctl.move_joints(names.HOME_ARM_QPOS)

    def _finish(self, record: PickRecord, start: float, sim0: float) -> PickRecord:
        record.seconds = time.perf_counter() - start
        record.sim_seconds = float(self.scene.data.time - sim0)
        return record

    def run(self) -> EpisodeResult:
        start = time.perf_counter()
        if self.clutter:
            picks, stopped = remove_clutter(self)
            on_table = [p.object for p in picks]
            result = EpisodeResult(
                self.cfg.plain(), picks, time.perf_counter() - start, on_table, stopped
            )
            return self._close(result)
        on_table = [n for n in self._order() if self._in_workspace(n)]
        records: dict[str, PickRecord] = {}
        for k, hand in enumerate(self.hands):
            left = [n for n in on_table if n not in records or records[n].outcome != "success"]
            if k:
                left = [n for n in left if records[n].outcome != "left the table"]
                if not left:
                    break
                self.change_hand(hand)
            for name in self._order():
                if name not in left:
                    continue
                if self._in_workspace(name):
                    record = self.pick_with_retries(name)
                else:  # knocked off the table, or carried away, by an earlier pick
                    record = PickRecord(name, "left the table", "moved by an earlier pick")
                record.hand = hand
                records[name] = _after(records.get(name), record)
        picks = [records[n] for n in on_table]
        result = EpisodeResult(self.cfg.plain(), picks, time.perf_counter() - start, on_table)
        return self._close(result)

    def _close(self, result: EpisodeResult) -> EpisodeResult:
        self.recorder.summary(result.summary())
        self.recorder.close()
        if self.viewer is not None:
            self.viewer.close()
        self.scene.close()
        return result


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None
