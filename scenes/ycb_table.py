"""The ycb_table scene: a table, the Panda at its edge, YCB-Video objects at rest, an RGB-D camera.

World frame: the floor is z = 0, the table top is z = TABLE_TOP, the Panda's
base (link0) stands on the table at the origin's x-y, and the camera looks
at the workspace from across the table, 0.8 to 1.2 m from every object.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field

import mujoco
import numpy as np

from scenes import placement_rules, placements
from scenes.camera import CameraIntrinsics, add_camera, look_at
from scenes.errors import SceneError
from scenes.objects.mjcf import COLLISION_GROUP, add_object
from scenes.objects.object_set import ObjectSet
from scenes.objects.random_texture import random_texture
from scenes.placements import PileBox, PileDrop, Placement, Region
from scenes.randomization import Randomization
from scenes.robot import build_robot_spec, hand_camera, names
from scenes.scene import Scene, SceneObject

TABLE_TOP = 0.75
TABLE_GEOM = "table_top"  # the table top's collision geom: a stable name
TABLE_X = (-0.2, 1.0)  # table extent, metres
TABLE_Y = (-0.6, 0.6)
WORKSPACE_X = (0.32, 0.70)  # where object centres are dropped
WORKSPACE_Y = (-0.28, 0.28)
REACH = (0.25, 0.78)  # horizontal distance from the robot base the arm can pick at
CAMERA_EYE = (1.30, 0.0, TABLE_TOP + 0.62)
CAMERA_TARGET = (0.52, 0.0, TABLE_TOP)
CAMERA_NAME = "rgbd"
KEY_LIGHT = "key"
TIMESTEP = 0.002


@dataclass(frozen=True)
class YcbTableConfig:
    n_objects: int | None = None  # None: the placement's default (5 apart, 10 in clutter)
    objects: tuple[str, ...] | None = None  # these exactly, instead of a random draw
    robot: str = "embedded"
    hand: str = "franka"  # "franka" (the parallel-jaw hand) or "suction" (a vacuum cup)
    hand_camera: bool = True  # the RGB-D camera on the flange (scenes.robot.hand_camera)
    randomization: Randomization = field(default_factory=Randomization)
    intrinsics: CameraIntrinsics = field(default_factory=CameraIntrinsics.realsense_d435)
    settle_max_time: float = 3.0  # simulated seconds
    settle_speed: float = 0.01  # m/s and rad/s under which an object counts as at rest
    still_moving: float = 0.03  # faster than this after settle_max_time: the scene is redrawn
    max_attempts: int = 8  # fresh draws before the scene is declared impossible
    # the same for pile and packed, where about half the draws roll an object out of reach or
    # leave one still moving: 24 fail together about once in ten million seeds
    clutter_attempts: int = 24
    max_penetration: float = 0.003  # metres
    # "drop": random orientations; "upright": each object standing in its model frame's upright
    # pose (z up, as the YCB-Video models are built) with a random yaw, as in YCB-Video's scenes;
    # "pile": dropped into a box that is then lifted away; "packed": upright, touching
    # (scenes.placements)
    placement: str = "drop"
    pile_box: PileBox = field(default_factory=PileBox)
    # Objects at rest stop being simulated until something awake touches them (MuJoCo's
    # sleeping islands), from the moment the scene has settled: the settled scene, and so every
    # rendered data set, is the same with or without it. The arm, being actuated, never sleeps.
    sleep: bool = True
    # velocity (m/s, rad/s) under which a body may fall asleep: at 1e-4 a settled heap's
    # contacts kept it trembling above the line, awake through every pick (docs/world.md)
    sleep_tolerance: float = 1e-3


# --- the static world --------------------------------------------------------------


def _add_world(spec: mujoco.MjSpec, rng: np.random.Generator, rand: Randomization) -> None:
    spec.option.timestep = TIMESTEP
    spec.stat.extent = 2.0  # fixes the clip planes: 2 cm near, 100 m far
    spec.stat.center = [0.4, 0.0, TABLE_TOP]
    spec.visual.map.znear = 0.01
    spec.visual.map.zfar = 50.0
    spec.visual.quality.offsamples = 0
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    _add_floor(spec)
    _add_table(spec, rng, rand)  # draws from rng before the lighting: the order is the scene
    _add_lighting(spec, rng, rand)


def _add_floor(spec: mujoco.MjSpec) -> None:
    floor_tex = spec.add_texture(
        name="floor",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.35, 0.35, 0.38],
        rgb2=[0.3, 0.3, 0.33],
        width=256,
        height=256,
    )
    floor_mat = spec.add_material(name="floor", texrepeat=[8, 8])
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = floor_tex.name
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.05], material=floor_mat.name
    )


def _add_table(spec: mujoco.MjSpec, rng: np.random.Generator, rand: Randomization) -> None:
    """The table, its colour and texture drawn from `rng` when randomised."""
    if rand.table:
        builtin = rng.choice(
            [
                mujoco.mjtBuiltin.mjBUILTIN_FLAT,
                mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            ]
        )
        rgb1 = rng.uniform(0.15, 0.9, 3)
        rgb2 = np.clip(rgb1 + rng.uniform(-0.25, 0.25, 3), 0, 1)
        repeat = float(rng.uniform(1, 12))
    else:
        builtin, rgb1, rgb2, repeat = (
            mujoco.mjtBuiltin.mjBUILTIN_FLAT,
            [0.62, 0.55, 0.47],
            [0.62, 0.55, 0.47],
            1.0,
        )
    table_tex = spec.add_texture(
        name="table",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=builtin,
        rgb1=list(rgb1),
        rgb2=list(rgb2),
        width=256,
        height=256,
        mark=mujoco.mjtMark.mjMARK_RANDOM,
        random=0.02,
        markrgb=list(np.clip(np.asarray(rgb1) * 0.8, 0, 1)),
    )
    table_mat = spec.add_material(name="table", texrepeat=[repeat, repeat], specular=0.1)
    table_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = table_tex.name
    cx, cy = np.mean(TABLE_X), np.mean(TABLE_Y)
    hx, hy = np.ptp(TABLE_X) / 2, np.ptp(TABLE_Y) / 2
    table = spec.worldbody.add_body(name="table", pos=[cx, cy, TABLE_TOP])
    table.add_geom(
        name=TABLE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, 0.02],
        pos=[0, 0, -0.02],
        material=table_mat.name,
    )
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        table.add_geom(
            name=f"table_leg{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.03, 0.03, (TABLE_TOP - 0.04) / 2],
            pos=[sx * (hx - 0.05), sy * (hy - 0.05), -0.04 - (TABLE_TOP - 0.04) / 2],
            rgba=[0.3, 0.3, 0.3, 1],
            contype=0,
            conaffinity=0,
        )


@dataclass(frozen=True)
class Lighting:
    """The key light's direction (pointing from the light) and intensity, the ambient level."""

    direction: np.ndarray
    diffuse: float
    ambient: float


def draw_lighting(rng: np.random.Generator, rand: Randomization) -> Lighting:
    if rand.lighting:
        azimuth, elevation = rng.uniform(-np.pi, np.pi), rng.uniform(np.radians(35), np.radians(85))
        diffuse, ambient = rng.uniform(0.35, 0.9), rng.uniform(0.1, 0.45)
    else:
        azimuth, elevation, diffuse, ambient = np.radians(150), np.radians(60), 0.7, 0.3
    direction = -np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    return Lighting(direction, float(diffuse), float(ambient))


def _add_lighting(spec: mujoco.MjSpec, rng: np.random.Generator, rand: Randomization) -> None:
    """One directional key light and the headlight's ambient, drawn from `rng` when
    randomised."""
    light = draw_lighting(rng, rand)
    spec.worldbody.add_light(
        name=KEY_LIGHT,
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        pos=[0.5, 0, 3],
        dir=light.direction.tolist(),
        diffuse=[light.diffuse] * 3,
        specular=[0.2] * 3,
        castshadow=False,
    )
    spec.visual.headlight.ambient = [light.ambient] * 3
    spec.visual.headlight.diffuse = [0.25] * 3
    spec.visual.headlight.specular = [0.0] * 3


def camera_pose(rng: np.random.Generator, rand: Randomization) -> np.ndarray:
    eye = np.asarray(CAMERA_EYE)
    if rand.camera_jitter > 0:
        eye = eye + rng.normal(0.0, rand.camera_jitter, 3)
    return look_at(eye, np.asarray(CAMERA_TARGET))


# --- objects -------------------------------------------------------------------------


def _choose_objects(
    object_set: ObjectSet, config: YcbTableConfig, rng: np.random.Generator
) -> list[str]:
    if config.objects is not None:
        chosen = list(config.objects)
        for n in chosen:
            object_set.info(n)  # raises with the known names
        if len(set(chosen)) != len(chosen):
            raise SceneError(f"each object appears at most once in a scene, got {chosen}")
        return chosen
    n = placement_rules.check_placement(config.placement, config.n_objects)
    if config.randomization.object_count is not None:
        lo, hi = config.randomization.object_count
        # A smaller object set than the range's top (five scanned objects) caps the draw; the
        # draws of larger sets are unchanged.
        n = int(rng.integers(min(lo, len(object_set)), min(hi, len(object_set)) + 1))
    if not 1 <= n <= len(object_set):
        raise SceneError(
            f"n_objects={n}, but the object set has {len(object_set)} objects (at most one of "
            f"each): ask for {len(object_set)} or fewer (--n-objects)"
        )
    return [str(s) for s in rng.choice(object_set.names, size=n, replace=False)]


def workspace(clutter: float = 0.0) -> Region:
    """Where `drop` and `upright` scatter object centres: the workspace, shrunk towards its
    centre by the randomisation's clutter (1: half its size)."""
    shrink = 1.0 - 0.5 * clutter
    c = np.array([np.mean(WORKSPACE_X), np.mean(WORKSPACE_Y)])
    h = np.array([np.ptp(WORKSPACE_X), np.ptp(WORKSPACE_Y)]) / 2 * shrink
    return Region((c[0] - h[0], c[0] + h[0]), (c[1] - h[1], c[1] + h[1]))


def drop_poses(
    object_set: ObjectSet,
    chosen: list[str],
    rng: np.random.Generator,
    clutter: float,
    placement: str = "drop",
    orientation=None,
) -> list[Placement] | None:
    """Orientations (random, or upright with a random yaw; or `orientation(name, rng)` when
    given) over non-overlapping footprints on the workspace, lowest point 5 mm above the table."""
    return placements.scattered(
        object_set, chosen, rng, workspace(clutter), TABLE_TOP, placement, orientation
    )


def clutter_poses(
    object_set: ObjectSet, chosen: list[str], rng: np.random.Generator, config: YcbTableConfig
) -> tuple[list[Placement] | list[PileDrop], np.ndarray]:
    """The pile's drops or the packed group's starting poses, and the centre they gather around
    (drawn near the workspace's)."""
    centre = workspace().centre + rng.uniform(-1, 1, 2) * config.pile_box.centre_jitter
    if config.placement == "pile":
        return placements.heaped(object_set, chosen, rng, centre, config.pile_box), centre
    return placements.packed(object_set, chosen, rng, centre, TABLE_TOP), centre


# --- build, settle, check --------------------------------------------------------------


def compile_scene(
    object_set: ObjectSet,
    config: YcbTableConfig,
    placements: list[Placement],
    rng: np.random.Generator,
    box_centre: np.ndarray | None = None,
) -> tuple[mujoco.MjModel, list[SceneObject], np.ndarray]:
    """The scene's model with the objects at `placements` (and, with `box_centre`, the pile's
    box around them); the objects, and the robot base's world position."""
    rand = config.randomization
    # The robot's spec is the root: attaching it under a prefix would rename its
    # joints and actuators away from the Menagerie's names.
    spec = build_robot_spec(config.robot, config.hand, config.hand_camera)
    spec.modelname = "ycb_table"
    base = np.array([0.0, 0.0, TABLE_TOP])
    spec.body(names.LINKS[0]).pos = base.tolist()
    for key in list(spec.keys):
        spec.delete(key)  # its qpos lacks the objects; the home pose is set by name instead
    _add_world(spec, rng, rand)
    cam_pose = camera_pose(rng, rand)
    add_camera(spec.worldbody, CAMERA_NAME, cam_pose, config.intrinsics)
    objects = []
    # Its own generator, drawn only when asked for: every other scene stays as it was.
    tex_rng = np.random.default_rng(rng.integers(2**63)) if rand.textures > 0 else None
    for p in placements:
        model = object_set.get(p.name)
        if tex_rng is not None and tex_rng.random() < rand.textures:
            model = dataclasses.replace(model, texture=random_texture(tex_rng, model.texture))
        obj_names = add_object(spec, model, p.pos, p.quat)
        objects.append(SceneObject(model=model, names=obj_names, obj_id=model.info.id))
    if box_centre is not None:
        _add_pile_box(spec, box_centre, config.pile_box)
    try:
        compiled = spec.compile()
    except ValueError as exc:
        raise SceneError(f"the scene does not compile: {exc}") from exc
    return compiled, objects, base


PILE_BOX = "pile_box"  # the mocap body of the pile's walls: a stable name


def _add_pile_box(spec: mujoco.MjSpec, centre: np.ndarray, box: PileBox) -> None:
    """Four walls on a mocap body around `centre`, never drawn (the collision group), lifted
    away once the heap inside is still (`_lift_pile_box`)."""
    body = spec.worldbody.add_body(name=PILE_BOX, pos=[centre[0], centre[1], TABLE_TOP], mocap=True)
    half, t, h = box.half_width, box.wall_thickness / 2, box.wall_height / 2
    for i, (dx, dy) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1))):
        size = [t, half + 2 * t, h] if dx else [half + 2 * t, t, h]
        body.add_geom(
            name=f"{PILE_BOX}_wall{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=size,
            pos=[dx * (half + t), dy * (half + t), h + 0.001],
            group=COLLISION_GROUP,
            rgba=[0.5, 0.5, 0.5, 0.3],
        )


def _parked(k: int) -> np.ndarray:
    """Where the k-th object waits for its drop: high above the floor, far from the table."""
    return np.array([-3.0, -2.0 + 0.5 * k, 5.0])


def _drop_into_box(
    model, data, objects: list[SceneObject], drops: list[PileDrop], box: PileBox
) -> None:
    """Drop the objects into the box one at a time (as VGN builds its piles), each from the
    drawn spot where the heap below it is lowest, just above the heap there; the ones still
    waiting are held where they are parked."""
    qadr = [model.jnt_qposadr[model.joint(o.names.joint).id] for o in objects]
    vadr = [model.jnt_dofadr[model.joint(o.names.joint).id] for o in objects]
    # The surface points, not the hulls' corners: a wide box's top has its corners outside a
    # small object's footprint.
    surfaces = [o.model.points for o in objects]

    def hold(waiting: range) -> None:
        for k in waiting:
            data.qpos[qadr[k] : qadr[k] + 7] = [*_parked(k), 1.0, 0.0, 0.0, 0.0]
            data.qvel[vadr[k] : vadr[k] + 6] = 0.0

    hold(range(len(objects)))
    mujoco.mj_forward(model, data)
    steps = max(1, int(box.drop_interval / model.opt.timestep))
    for k, drop in enumerate(drops):
        body = [data.body(o.names.body) for o in objects[:k]]
        heap = np.vstack(
            [p @ b.xmat.reshape(3, 3).T + b.xpos for p, b in zip(surfaces, body, strict=False)]
            or [np.zeros((0, 3))]
        )

        def height_at(centre: np.ndarray, drop=drop, heap=heap) -> float:
            """The heap's top under the object's footprint (1 cm wider) centred at `centre`."""
            near = np.all(np.abs(heap[:, :2] - centre) <= drop.footprint + 0.01, axis=1)
            return float(heap[near, 2].max()) if near.any() else TABLE_TOP

        centres = drop.spots + drop.centre
        heights = [height_at(c) for c in centres]
        best = int(np.argmin(heights))
        x, y = drop.spots[best]
        data.qpos[qadr[k] : qadr[k] + 3] = [
            x,
            y,
            heights[best] + box.drop_height + drop.origin_height,
        ]
        data.qpos[qadr[k] + 3 : qadr[k] + 7] = drop.quat
        data.qvel[vadr[k] : vadr[k] + 6] = 0.0
        for _ in range(0, steps, 10):
            mujoco.mj_step(model, data, nstep=10)
            hold(range(k + 1, len(objects)))


def _lift_pile_box(model, data, box: PileBox) -> None:
    """Raise the box off the heap at `box.lift_speed`, then take its walls out of the world:
    parked far above it, colliding with nothing."""
    mocap = model.body_mocapid[model.body(PILE_BOX).id]
    top = data.mocap_pos[mocap, 2] + box.wall_height + 0.05
    rise = box.lift_speed * model.opt.timestep * 10
    while data.mocap_pos[mocap, 2] < top:
        data.mocap_pos[mocap, 2] += rise
        mujoco.mj_step(model, data, nstep=10)
    _take_away_pile_box(model, data)
    mujoco.mj_forward(model, data)


def _take_away_pile_box(model, data) -> None:
    """The box's walls out of the world: parked far above it, colliding with nothing."""
    walls = model.geom_bodyid == model.body(PILE_BOX).id
    model.geom_contype[walls] = 0
    model.geom_conaffinity[walls] = 0
    data.mocap_pos[model.body_mocapid[model.body(PILE_BOX).id], 2] = TABLE_TOP + 10.0


def set_home(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    for joint, q in zip(names.ARM_JOINTS, names.HOME_ARM_QPOS, strict=True):
        data.joint(joint).qpos = q
        data.actuator(names.ARM_ACTUATORS[names.ARM_JOINTS.index(joint)]).ctrl = q
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, names.GRIPPER_ACTUATOR) < 0:
        return  # the vacuum cup: no fingers to open
    for joint in names.FINGER_JOINTS:
        data.joint(joint).qpos = names.FINGER_OPEN
    data.actuator(names.GRIPPER_ACTUATOR).ctrl = names.GRIPPER_CTRL_OPEN


def _settle(model, data, objects: list[SceneObject], config: YcbTableConfig) -> float:
    """Step until every object is at rest; returns the simulated time it took."""
    dofs = np.concatenate(
        [
            np.arange(
                model.jnt_dofadr[model.joint(o.names.joint).id],
                model.jnt_dofadr[model.joint(o.names.joint).id] + 6,
            )
            for o in objects
        ]
    )
    steps_per_check = 25
    max_steps = int(config.settle_max_time / model.opt.timestep)
    for step in range(0, max_steps, steps_per_check):
        mujoco.mj_step(model, data, nstep=steps_per_check)
        if step * model.opt.timestep > 0.2 and np.abs(data.qvel[dofs]).max() < config.settle_speed:
            break
    return float(data.time)


def _problems(
    model, data, objects: list[SceneObject], config: YcbTableConfig, cam_to_world: np.ndarray
) -> list[str]:
    """Why a settled scene is unusable, or [] if it is fine."""
    found = []
    if not np.all(np.isfinite(data.qpos)):
        return ["physics diverged"]
    body_of = {model.body(o.names.body).id: o.name for o in objects}
    table_id = model.body("table").id
    for c in data.contact[: data.ncon]:
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if (b1 in body_of or b2 in body_of) and c.dist < -config.max_penetration:
            other = body_of.get(b2, "table" if b2 == table_id else model.body(b2).name)
            found.append(
                f"{body_of.get(b1, model.body(b1).name)} penetrates {other} "
                f"by {-c.dist * 1000:.1f} mm"
            )
    world_to_cam = np.linalg.inv(cam_to_world)
    for o in objects:
        dof = model.jnt_dofadr[model.joint(o.names.joint).id]
        if np.abs(data.qvel[dof : dof + 6]).max() > config.still_moving:
            found.append(f"{o.name} is still moving after {config.settle_max_time} s")
        body = data.body(o.names.body)
        pos, rot = body.xpos, body.xmat.reshape(3, 3)
        pts = o.model.points @ rot.T + pos
        if pts[:, 2].min() < TABLE_TOP - 0.01 or not (
            TABLE_X[0] < pos[0] < TABLE_X[1] and TABLE_Y[0] < pos[1] < TABLE_Y[1]
        ):
            found.append(f"{o.name} fell off the table")
            continue
        r = np.hypot(pos[0], pos[1])
        if not REACH[0] <= r <= REACH[1]:
            found.append(f"{o.name} is out of reach ({r:.2f} m from the base)")
        cam_pts = pts @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
        uv = config.intrinsics.project(cam_pts)
        inside = (
            (uv[:, 0] >= 0)
            & (uv[:, 0] <= config.intrinsics.width - 1)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] <= config.intrinsics.height - 1)
        )
        if not inside.all() or cam_pts[:, 2].min() <= 0:
            found.append(f"{o.name} is partly outside the camera's view")
    return found


def _episode_physics(model: mujoco.MjModel, config: YcbTableConfig) -> None:
    """The physics options that hold from the settled scene on (`YcbTableConfig.sleep`)."""
    if config.sleep:
        model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        model.opt.sleep_tolerance = config.sleep_tolerance


def _scene(seed: int, config: YcbTableConfig, model, data, objects, base, settle_time) -> Scene:
    _episode_physics(model, config)
    return Scene(
        name="ycb_table",
        seed=seed,
        robot=config.robot,
        hand=config.hand,
        model=model,
        data=data,
        objects=objects,
        camera=CAMERA_NAME,
        intrinsics=config.intrinsics,
        table_top_z=TABLE_TOP,
        robot_base=base,
        settle_time=settle_time,
        other_cameras=(
            {names.HAND_CAMERA: hand_camera.DEFAULT.intrinsics} if config.hand_camera else {}
        ),
    )


def _rebuilder(seed, object_set, config, start, drawn, box, settle_time):
    """The scene's world compiled again with another hand: the same objects, textures,
    lighting and camera (`compile_scene` drawing from the generator as it was), the pile's box
    already gone; `Scene.with_hand` then carries the state over. Not built anew from the seed:
    with another hand at home, a draw that one hand's links would touch may pass, and the world
    would not be the one the episode saw."""

    def rebuild(hand: str) -> Scene:
        cfg = dataclasses.replace(config, hand=hand)
        rng = np.random.default_rng()
        rng.bit_generator.state = copy.deepcopy(drawn)
        model, objects, base = compile_scene(object_set, cfg, start, rng, box)
        data = mujoco.MjData(model)
        set_home(model, data)
        if box is not None:
            _take_away_pile_box(model, data)
        mujoco.mj_forward(model, data)
        scene = _scene(seed, cfg, model, data, objects, base, settle_time)
        scene.rebuild = rebuild
        return scene

    return rebuild


def build_ycb_table(
    seed: int = 0, object_set: ObjectSet | None = None, config: YcbTableConfig = YcbTableConfig()
) -> Scene:
    object_set = object_set or ObjectSet.embedded()
    placement_rules.check_placement(config.placement, config.n_objects)
    rng = np.random.default_rng(seed)
    problems: list[str] = []
    clutter = config.placement in placement_rules.CLUTTER
    attempts = config.clutter_attempts if clutter else config.max_attempts
    for _attempt in range(attempts):
        chosen = _choose_objects(object_set, config, rng)
        centre = None
        if clutter:
            poses, centre = clutter_poses(object_set, chosen, rng, config)
        else:
            poses = drop_poses(
                object_set, chosen, rng, config.randomization.clutter, config.placement
            )
        if poses is None:
            problems = [f"{len(chosen)} objects ({', '.join(chosen)}) do not fit on the workspace"]
            continue
        box = centre if config.placement == "pile" else None
        start = (
            [Placement(d.name, _parked(k), np.array([1.0, 0, 0, 0])) for k, d in enumerate(poses)]
            if box is not None
            else poses
        )
        drawn = copy.deepcopy(rng.bit_generator.state)  # what compile_scene draws from
        model, objects, base = compile_scene(object_set, config, start, rng, box)
        data = mujoco.MjData(model)
        set_home(model, data)
        mujoco.mj_forward(model, data)
        if box is not None:
            _drop_into_box(model, data, objects, poses, config.pile_box)
        settle_time = _settle(model, data, objects, config)
        if box is not None:
            _lift_pile_box(model, data, config.pile_box)
            settle_time = _settle(model, data, objects, config)
        data.time = 0.0
        scene = _scene(seed, config, model, data, objects, base, settle_time)
        problems = _problems(model, data, objects, config, scene.camera_pose())
        if not problems:
            scene.rebuild = _rebuilder(seed, object_set, config, start, drawn, box, settle_time)
            return scene
    raise SceneError(
        f"no valid ycb_table scene for seed {seed} in {attempts} attempts; last: "
        f"{'; '.join(problems)}. Use fewer objects or less clutter"
    )
