"""The clutter-removal protocol (as VGN's and GIGA's): look, take the object the camera says
should go next (`pick_order`; never one another lies on), and again, until the table looks
clear, two grasps in a row have failed, or no object seen has a plan; with tool changes, the
other hand then goes on, in turn, for as long as a round of every hand lifts something.

Only the scoring reads the simulator: which objects a pick knocked off the table or pushed out
of the arm's reach (counted against that pick), and whether an attempt succeeded.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Protocol

import numpy as np

from grasp_demo.episodes.records import PickRecord, TableView
from grasp_demo.planning import pick_order
from scenes.scene import Scene
from scenes.ycb_table import REACH, TABLE_X, TABLE_Y


class Episode(Protocol):
    """What the protocol asks of an episode (grasp_demo.episodes.episode.Episode)."""

    scene: Scene
    cfg: object  # an EpisodeConfig: max_attempts is read
    hands: list[str]

    def view(self) -> TableView: ...

    def pick(
        self, name: str, exclude: frozenset[int] = frozenset(), view: TableView | None = None
    ) -> PickRecord: ...

    def change_hand(self, hand: str) -> None: ...

    def put_in_bin(self, name: str) -> None: ...


CLEAR = "the table looks clear"
TWO_FAILED = "two failed grasps in a row"
NO_PLAN = "no object seen has a plan"
# ... but for those another lies on (`pick_order`: lifted from under, they would carry it along)
ONLY_UNDER = "no object seen has a plan but those under another"
LEFT = "left the table"
NOT_ATTEMPTED = "not attempted"  # seen, but the episode stopped before its turn


def _state(episode: Episode) -> dict[str, str]:
    """Where each object is by the simulator (scoring only): on the table in reach, on the
    table out of reach, or off the table."""
    out = {}
    for o in episode.scene.objects:
        x, y, z = episode.scene.object_pose(o.name)[:3, 3]
        if z < episode.scene.table_top_z - 0.05 or not (
            TABLE_X[0] < x < TABLE_X[1] and TABLE_Y[0] < y < TABLE_Y[1]
        ):
            out[o.name] = "off"
        else:
            r = np.hypot(x - episode.scene.robot_base[0], y - episode.scene.robot_base[1])
            out[o.name] = "reach" if REACH[0] <= r <= REACH[1] else "out of reach"
    return out


def _merge(before: PickRecord | None, this: PickRecord) -> PickRecord:
    """An object's record after another attempt on it: the latest, with the attempts before
    counted (those that moved the arm) and their outcomes kept."""
    if before is None:
        this.first_attempt = this.outcome
        return this
    moved = before.outcome in ("success", "failed")
    this.attempts = before.attempts + 1 if moved else 1
    this.first_attempt = before.first_attempt if moved else this.outcome
    this.earlier = before.earlier + ([f"{before.hand}: {before.outcome}: {before.reason}"])
    this.earlier_grasps = before.earlier_grasps + [before.grasp]
    this.seconds += before.seconds
    this.sim_seconds += before.sim_seconds
    this.knocked_off = before.knocked_off + this.knocked_off
    this.out_of_reach = before.out_of_reach + this.out_of_reach
    return this


def _plan_failure(records: dict, record: PickRecord) -> None:
    """Keep a planning failure unless the object already has an attempt on record."""
    before = records.get(record.object)
    if before is None or before.outcome not in ("success", "failed"):
        records[record.object] = record


def _clear_with(episode: Episode, hand: str, records: dict, turn: list[int], seen: set[str]) -> str:
    """One hand's turn at the table; why it stopped. `seen` gathers the objects it saw."""
    failures = 0
    tried: dict[str, set[int]] = defaultdict(set)
    attempts: dict[str, int] = defaultdict(int)
    known = {o.name for o in episode.scene.objects}
    models = {o.name: o.model.points for o in episode.scene.objects}
    while True:
        view = episode.view()
        now = set(view.result.poses) | (set(view.observed) & known)
        seen |= now
        if not now:
            return CLEAR
        open_ = {
            k: models[k] @ T[:3, :3].T + T[:3, 3]
            for k, T in view.result.poses.items()
            if attempts[k] < episode.cfg.max_attempts
        }
        ranked = pick_order.rank(view.observed, open_, view.result.confident)
        before = _state(episode)
        record, under = None, False
        for candidate in ranked:
            if candidate.carries:
                under = True
                continue
            r = episode.pick(candidate.name, exclude=frozenset(tried[candidate.name]), view=view)
            r.hand = hand
            if r.outcome in ("no grasp", "not perceived"):
                _plan_failure(records, r)
                continue
            record = r
            break
        for k, why in view.unseen.items():
            if k in known and k not in records:
                records[k] = PickRecord(k, "not perceived", why, hand=hand)
        if record is None:
            return ONLY_UNDER if under else NO_PLAN
        turn[0] += 1
        record.turn = turn[0]
        _score_displacement(episode, record, before, records)
        name = record.object
        if record.outcome == "success":
            episode.put_in_bin(name)
        records[name] = _merge(records.get(name), record)
        attempts[name] += 1
        if record.outcome == "failed":
            failures += 1
            tried[name].add(record.grasp)
            if failures >= 2:
                return TWO_FAILED
        else:
            failures = 0


def _score_displacement(episode: Episode, record: PickRecord, before: dict, records) -> None:
    """The objects this attempt moved off the table or out of reach, against it."""
    after = _state(episode)
    for k, was in before.items():
        if k == record.object or was == "off":
            continue
        if after[k] == "off":
            record.knocked_off.append(k)
            records[k] = PickRecord(
                k, LEFT, f"knocked off by the pick of {record.object}", hand=record.hand
            )
        elif after[k] == "out of reach" and was == "reach":
            record.out_of_reach.append(k)


def remove_clutter(episode: Episode) -> tuple[list[PickRecord], list[str]]:
    """Every object's record in the order they were placed, and why each hand stopped. With
    several hands, the tools change in turn (franka, suction, franka, ...) for as long as a
    round of every hand lifts something: what one hand left may open up once the other has
    taken its neighbours."""
    placed = [o.name for o in episode.scene.objects]
    records: dict[str, PickRecord] = {}
    stopped, turn, seen = [], [0], set()
    idle = 0  # consecutive hand turns that lifted nothing
    k = 0
    while idle < len(episode.hands) and (len(episode.hands) > 1 or k == 0):
        hand = episode.hands[k % len(episode.hands)]
        if k:
            done = ("success", LEFT)
            if all(records.get(n) is not None and records[n].outcome in done for n in placed):
                break
            episode.change_hand(hand)
        before = sum(r.outcome == "success" for r in records.values())
        why = _clear_with(episode, hand, records, turn, seen)
        stopped.append(f"{hand}: {why}")
        lifted = sum(r.outcome == "success" for r in records.values()) - before
        idle = 0 if lifted else idle + 1
        if why == CLEAR:
            break
        k += 1
    for n in placed:
        if n in records:
            continue
        if n in seen:
            records[n] = PickRecord(n, NOT_ATTEMPTED, f"seen, but {stopped[-1]} first")
        else:
            records[n] = PickRecord(n, "not perceived", "never seen on the table")
    return [records[n] for n in placed], stopped
