"""What an episode records: each object's pick, the camera's look at the table, the episode's
result (its summary is a line of an evaluation's journal)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from grasp_demo.episodes.pose_sources import PoseResult
from scenes.frame import Frame


@dataclass
class PickRecord:
    object: str
    outcome: str  # success | failed | no grasp | not perceived
    reason: str
    pose_error: float | None = None  # ADD(S) of the estimated pose, metres
    translation_error: float | None = None
    rotation_error_deg: float | None = None
    score: float | None = None  # verified pose sources: the pose's verification score
    margin: float | None = None  # and its margin to the best other pose (None: no other)
    confident: bool | None = None  # verified pose sources: False when the pose is ambiguous
    explains: bool | None = None  # and whether its model explains the mask (confidence needs it)
    from_prior: bool | None = None  # and whether it came from the last frame's verification
    from_network: bool | None = None  # or from the network's pose alone (no full search)
    widened: bool | None = None  # or by the wider search (the full one's best explained no mask)
    lift: float | None = None  # how far the object rose, metres
    attempts: int = 1  # grasps tried on this object (a failure is followed by the next plan)
    first_attempt: str = ""  # the outcome of the first attempt
    grasp: int | None = None  # the executed candidate's index in the object's GraspSet
    twist: float | None = None  # the weight's torque about the hand's weakest axis there, N m
    earlier: list[str] = field(default_factory=list)  # the outcomes of the attempts before
    # the candidate each of `earlier` executed, its index in that hand's GraspSet (None: none)
    earlier_grasps: list[int | None] = field(default_factory=list)
    rivals: int = 0  # an ambiguous pose: the other hypotheses every grasp had to suit
    # The second look, where one was taken: the rivals before it, the view's disagreement, its
    # wall time; "" where none was needed, else why none was taken or what it found.
    look: str = ""
    rivals_before_look: int = 0
    views: int = 1  # the views its pose was verified against: the fixed camera's and the looks'
    look_seconds: float = 0.0
    seconds: float = 0.0  # wall time of this pick: perception, planning and motion
    sim_seconds: float = 0.0
    hand: str = "franka"  # the hand of the last attempt
    # clutter removal: the turn of its last attempt in the episode (1: taken first), and the
    # objects its attempts knocked off the table or pushed out of the arm's reach
    turn: int | None = None
    knocked_off: list[str] = field(default_factory=list)
    out_of_reach: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class TableView:
    """One look of the fixed camera: the frame, every detection's observed world points, the
    pose source's estimates, why objects seen too little were not perceived, and the points over
    the table that neither a mask nor an estimate explains (`planning.unexplained`)."""

    frame: Frame
    observed: dict[str, np.ndarray]
    result: PoseResult
    unseen: dict[str, str]
    unexplained: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


@dataclass
class EpisodeResult:
    config: dict
    picks: list[PickRecord]
    seconds: float
    on_table: list[str] = field(default_factory=list)  # the objects on the table at the start
    # clutter removal: why each hand stopped ("franka: two failed grasps in a row")
    stopped: list[str] = field(default_factory=list)

    @property
    def cleared(self) -> int:
        """Objects on the table at the start that were picked (lifted and held)."""
        return sum(p.outcome == "success" for p in self.picks)

    def summary(self) -> dict:
        return {
            "config": self.config,
            "seconds": self.seconds,
            "on_table": self.on_table,
            "cleared": self.cleared,
            "stopped": self.stopped,
            "picks": [asdict(p) for p in self.picks],
        }
