"""What executed grasps did before: each candidate's holds and slips in earlier episodes, read
as its chance to hold, so that the planner prefers the candidates that held.

A candidate's chance is the mean of a Beta posterior over its trials,

    p_k = (h_k + s * p_o) / (n_k + s),    p_o = (h_o + s * p_h) / (n_o + s),

where h_k of its n_k trials held, p_o is what an untried candidate of the object is expected
to do (h_o of all its n_o trials held), p_h the same over every trial of the hand, (H + 1) /
(N + 2), and s the prior's strength in trials. The planner ranks by score x p_k.

Only outcomes that the candidate decides count: it held (a success), the object slipped out,
it lifted too little (the object swung down), the fingers closed on nothing or the cup found no
seal; a stall or a neighbour lifted along says more about the heap than about the grasp.
Trials are read from episodes with the simulator's poses only, where a slip cannot be the
estimate's fault.

The experience of one object applies only to the very candidate set it was gathered on: it
keeps a digest of the set's poses, and a set that differs (a new sampling version, another
model under the same name) is planned without it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from scenes.disk_cache import content_key

if TYPE_CHECKING:  # light: the commands read a file of it while they check their arguments
    from grasp_demo.planning.grasps import GraspSet

# The file shipped beside this module, built from training seeds by `python -m
# grasp_demo.experience` (docs/clutter.md, "Grasps that slipped before").
DEFAULT_PATH = Path(__file__).with_name("grasp_experience.json")
FORMAT = 1

HELD = "held"
FAILED = "failed"
# The failed attempts' reasons (grasp_demo.episodes.episode, the hands) that the candidate
# itself decides.
CANDIDATE_FAILURES = (
    "the object slipped",
    "lifted only",
    "closing: the gripper closed on nothing",
    "sealing: no seal",
)
OUTCOMES = ("success", "failed", "no grasp", "not perceived", "not attempted", "left the table")


@dataclass(frozen=True)
class ExperienceConfig:
    strength: float = 4.0  # the prior's weight, in trials


@dataclass
class ObjectExperience:
    """One object's trials with one hand: counts by candidate index, and the digest of the
    candidate set they index."""

    digest: str
    held: dict[int, int] = field(default_factory=dict)
    failed: dict[int, int] = field(default_factory=dict)

    def add(self, candidate: int, held: bool) -> None:
        counts = self.held if held else self.failed
        counts[candidate] = counts.get(candidate, 0) + 1

    @property
    def trials(self) -> int:
        return sum(self.held.values()) + sum(self.failed.values())

    @property
    def holds(self) -> int:
        return sum(self.held.values())

    def chance(
        self, n_candidates: int, hand_rate: float, cfg: ExperienceConfig = ExperienceConfig()
    ) -> np.ndarray:
        """(K,) each candidate's posterior chance to hold (the formula above), given the hand's
        rate over all its trials."""
        held = np.zeros(n_candidates)
        tried = np.zeros(n_candidates)
        for k, v in self.held.items():
            held[k] += v
            tried[k] += v
        for k, v in self.failed.items():
            tried[k] += v
        s = cfg.strength
        base = (self.holds + s * hand_rate) / (self.trials + s)
        return (held + s * base) / (tried + s)


def grasp_digest(grasps: GraspSet) -> str:
    """A digest of the candidates' poses: experience indexes this very set."""
    return content_key([np.asarray(grasps.poses, np.float64)])


@dataclass
class GraspExperience:
    """Every object's trials, by hand name and object name."""

    hands: dict[str, dict[str, ObjectExperience]] = field(default_factory=dict)
    source: str = ""  # what the trials came from (the episodes' commands)
    config: ExperienceConfig = ExperienceConfig()

    def of(self, hand: str, name: str) -> ObjectExperience | None:
        return self.hands.get(hand, {}).get(name)

    def hand_rate(self, hand: str) -> float:
        """The share of the hand's trials that held, (H + 1) / (N + 2)."""
        objects = self.hands.get(hand, {}).values()
        return (sum(o.holds for o in objects) + 1) / (sum(o.trials for o in objects) + 2)

    def weigh(self, hand: str, name: str, grasps: GraspSet) -> GraspSet:
        """`grasps` with each candidate's chance to hold, where this experience knows this very
        candidate set; else `grasps` unchanged."""
        known = self.of(hand, name)
        if known is None or not grasps.feasible or known.digest != grasp_digest(grasps):
            return grasps
        if max([*known.held, *known.failed], default=-1) >= len(grasps):
            return grasps
        chance = known.chance(len(grasps), self.hand_rate(hand), self.config)
        return dataclasses.replace(grasps, held=chance)

    def add(self, hand: str, name: str, digest: str, candidate: int, held: bool) -> None:
        objects = self.hands.setdefault(hand, {})
        if name not in objects:
            objects[name] = ObjectExperience(digest)
        elif objects[name].digest != digest:
            raise ValueError(
                f"{name}'s trials with the {hand} hand index two different candidate sets; "
                "build the experience from episodes of one version of the grasp candidates"
            )
        objects[name].add(candidate, held)

    def to_json(self) -> dict:
        return {
            "format": FORMAT,
            "source": self.source,
            "strength": self.config.strength,
            "hands": {
                hand: {
                    name: {
                        "digest": o.digest,
                        "held": {str(k): v for k, v in sorted(o.held.items())},
                        "failed": {str(k): v for k, v in sorted(o.failed.items())},
                    }
                    for name, o in sorted(objects.items())
                }
                for hand, objects in sorted(self.hands.items())
            },
        }

    @classmethod
    def from_json(cls, data: dict) -> GraspExperience:
        if data.get("format") != FORMAT:
            raise ValueError(
                f"grasp experience of format {data.get('format')!r}, this version reads "
                f"{FORMAT}: build it again with `python -m grasp_demo.experience`"
            )
        hands = {
            hand: {
                name: ObjectExperience(
                    o["digest"],
                    {int(k): int(v) for k, v in o["held"].items()},
                    {int(k): int(v) for k, v in o["failed"].items()},
                )
                for name, o in objects.items()
            }
            for hand, objects in data["hands"].items()
        }
        return cls(hands, data.get("source", ""), ExperienceConfig(float(data["strength"])))

    def save(self, path: Path) -> None:
        """Written atomically: a stop never leaves half a file."""
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(self.to_json(), f, indent=1)
            f.write("\n")
        os.chmod(tmp, 0o644)  # mkstemp's file is the owner's alone
        os.replace(tmp, path)


def load_experience(path: Path | str | None) -> GraspExperience:
    """The experience at `path`; "none" or None: no experience (every candidate as its score
    says); "default": the shipped file."""
    if path is None or str(path) == "none":
        return GraspExperience()
    path = DEFAULT_PATH if str(path) == "default" else Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"no grasp experience at {path}: build one with `python -m grasp_demo.experience "
            "REPORT_DIR ... --out FILE`, or pass 'none' to plan without"
        )
    return GraspExperience.from_json(json.loads(path.read_text()))


def trial_outcome(outcome: str, reason: str) -> str | None:
    """HELD or FAILED where the attempt's outcome says how the candidate held; None where it
    says more about the heap than about the grasp (a stall, a neighbour lifted along)."""
    if outcome == "success":
        return HELD
    if outcome != "failed":
        return None
    return FAILED if reason.startswith(CANDIDATE_FAILURES) else None


@dataclass(frozen=True)
class Trial:
    hand: str
    name: str
    candidate: int
    held: bool


def trials(episodes: Iterable[dict]) -> list[Trial]:
    """Every attempt of the episodes (their journal lines, `episodes.jsonl`) that says how its
    candidate held, from episodes with the simulator's poses only."""
    out = []
    for episode in episodes:
        if episode["config"]["pose_source"] != "oracle":
            continue
        for pick in episode["picks"]:
            earlier = pick.get("earlier", [])
            # journals from before 25 December 2026 name no earlier attempt's candidate
            candidates = pick.get("earlier_grasps") or [None] * len(earlier)
            attempts = list(zip(earlier, candidates, strict=True))
            attempts.append((f"{pick['hand']}: {pick['outcome']}: {pick['reason']}", pick["grasp"]))
            for text, candidate in attempts:
                hand, outcome, reason = _attempt(text, pick["hand"])
                kind = trial_outcome(outcome, reason)
                if kind is not None and candidate is not None:
                    out.append(Trial(hand, pick["object"], int(candidate), kind == HELD))
    return out


def _attempt(text: str, hand: str) -> tuple[str, str, str]:
    """(hand, outcome, reason) of an earlier attempt's line: "hand: outcome: reason" where a
    tool change lies between them, "outcome: reason" (the pick's own hand) where not."""
    first, _, rest = text.partition(": ")
    if first in OUTCOMES:
        return hand, first, rest
    outcome, _, reason = rest.partition(": ")
    return first, outcome, reason
