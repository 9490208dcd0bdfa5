"""Wall time by phase (render, physics, segmentation, pose network, verification, planning, IK,
recording, ...), for `grasp_demo.run --profile` and the benchmarks.

Code marks its phases with `with phase("physics"):`; outside `profiling()` that costs one
check. Phases nest, and each second counts for the innermost phase open at the time, so the
phases add up to the measured total (time in no phase is reported as "other").
"""

from __future__ import annotations

import functools
import threading
import time
from collections import Counter, defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

_active: Profile | None = None


@dataclass
class Profile:
    """Seconds and calls per phase, and the wall time from the start to the end."""

    seconds: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    calls: Counter = field(default_factory=Counter)
    # Each call's wall time with the phases inside it (for a median per call), and the items a
    # phase handled where it handles several at once (`count`: a frame's objects).
    inclusive: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    items: Counter = field(default_factory=Counter)
    total: float = 0.0
    # Phases count in the thread that started the profile only: one stack cannot follow
    # several threads (time the others spend shows as the main thread's wait for them).
    thread: int = field(default_factory=threading.get_ident)
    _stack: list[str] = field(default_factory=list)
    _started: list[float] = field(default_factory=list)
    _mark: float = 0.0

    def _switch(self) -> None:
        now = time.perf_counter()
        if self._stack:
            self.seconds[self._stack[-1]] += now - self._mark
        self._mark = now

    def enter(self, name: str) -> None:
        self._switch()
        self._stack.append(name)
        self._started.append(self._mark)
        self.calls[name] += 1

    def leave(self) -> None:
        self._switch()
        self.inclusive[self._stack.pop()].append(self._mark - self._started.pop())

    def median_ms(self, name: str) -> float | None:
        """The median call of phase `name`, the phases inside it included; None if uncalled."""
        calls = sorted(self.inclusive.get(name, ()))
        if not calls:
            return None
        mid = len(calls) // 2
        return 500 * (calls[mid] + calls[~mid])

    def ms_per_item(self, name: str) -> float | None:
        """Phase `name`'s own seconds per item it handled (`count`), in ms; None without."""
        n = self.items.get(name, 0)
        return 1000 * self.seconds.get(name, 0.0) / n if n else None

    def rows(self) -> list[tuple[str, float, int]]:
        """(phase, seconds, calls), longest first, "other" last (time in no phase)."""
        rows = sorted(((n, s, self.calls[n]) for n, s in self.seconds.items()), key=lambda r: -r[1])
        return rows + [("other", max(0.0, self.total - sum(self.seconds.values())), 0)]

    def table(self) -> str:
        rows = self.rows()
        w = max(26, *(len(name) for name, _, _ in rows))
        lines = [f"{'phase':{w}s} {'seconds':>8s} {'share':>6s} {'calls':>7s} {'ms/call':>8s}"]
        for name, s, n in rows:
            per = f"{1000 * s / n:8.2f}" if n else f"{'':8s}"
            share = 100 * s / self.total if self.total else 0.0
            lines.append(f"{name:{w}s} {s:8.2f} {share:5.1f}% {n or '':>7} {per}")
        lines.append(f"{'total':{w}s} {self.total:8.2f}")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        phases = {n: {"seconds": s, "calls": c} for n, s, c in self.rows()}
        for n, entry in phases.items():
            median = self.median_ms(n)
            if median is not None:
                entry["median_ms_inclusive"] = median
            if self.items.get(n):
                entry["items"] = self.items[n]
        return {"total_s": self.total, "phases": phases}


def _here() -> Profile | None:
    """The running profile, if this is the thread that started it."""
    p = _active
    return p if p is not None and threading.get_ident() == p.thread else None


@contextmanager
def phase(name: str) -> Iterator[None]:
    """Time the block as `name` while a profile is running; nothing otherwise."""
    p = _here()
    if p is None:
        yield
        return
    p.enter(name)
    try:
        yield
    finally:
        p.leave()


def count(name: str, items: int) -> None:
    """Record that phase `name` handles `items` things at once (a frame's objects), for its time
    per item; nothing outside a profile."""
    p = _here()
    if p is not None:
        p.items[name] += items


@contextmanager
def profiling() -> Iterator[Profile]:
    """A profile of the block: every `phase` inside it is timed."""
    global _active
    if _active is not None:
        raise RuntimeError("a profile is already running; profiles do not nest")
    p = Profile()
    start = p._mark = time.perf_counter()
    _active = p
    try:
        yield p
    finally:
        _active = None
        p.total = time.perf_counter() - start


def timed(name: str):
    """A decorator: every call of the function is the phase `name`."""

    def wrap(fn):
        @functools.wraps(fn)
        def timed_fn(*args, **kwargs):
            if _here() is None:  # no generator made: this runs on every mj_step's tick
                return fn(*args, **kwargs)
            with phase(name):
                return fn(*args, **kwargs)

        return timed_fn

    return wrap
