"""Phase timing: each second counts for the innermost open phase, the phases and "other" add up
to the total, and outside a profile a phase costs nothing and records nothing."""

from __future__ import annotations

import pytest

from scenes import profiling


class _Clock:
    """A clock that moves only when told: the accounting is checked exactly."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch) -> _Clock:
    c = _Clock()
    monkeypatch.setattr(profiling.time, "perf_counter", c)
    return c


def test_nested_phases_count_for_the_innermost_and_add_up_to_the_total(clock):
    with profiling.profiling() as p:
        clock.now += 1.0  # in no phase: "other"
        with profiling.phase("planning"):
            clock.now += 2.0
            with profiling.phase("IK"):
                clock.now += 3.0
            clock.now += 0.5
        with profiling.phase("IK"):
            clock.now += 1.0
    assert p.total == 7.5
    assert p.seconds == {"planning": 2.5, "IK": 4.0}
    assert p.calls == {"planning": 1, "IK": 2}
    rows = {name: (s, n) for name, s, n in p.rows()}
    assert rows["other"] == (1.0, 0) and [r[0] for r in p.rows()] == ["IK", "planning", "other"]
    assert "IK" in p.table() and p.as_dict()["phases"]["IK"] == {
        "seconds": 4.0,
        "calls": 2,
        "median_ms_inclusive": 2000.0,  # calls of 3 s and 1 s
    }


def test_a_decorated_function_is_its_phase_and_a_raise_closes_it(clock):
    @profiling.timed("render")
    def render(fail: bool = False) -> str:
        clock.now += 2.0
        if fail:
            raise ValueError("no camera")
        return "frame"

    with profiling.profiling() as p:
        assert render() == "frame"
        with pytest.raises(ValueError):
            render(fail=True)
        clock.now += 1.0
    assert p.seconds == {"render": 4.0} and p.calls["render"] == 2
    assert p.rows()[-1] == ("other", 1.0, 0)


def test_outside_a_profile_nothing_is_recorded_and_profiles_do_not_nest(clock):
    with profiling.phase("physics"):
        clock.now += 1.0
    with profiling.profiling() as p:
        with pytest.raises(RuntimeError, match="already running"):
            with profiling.profiling():
                pass
    assert dict(p.seconds) == {}


def test_phases_in_other_threads_are_not_counted_and_leave_the_stack_alone(clock):
    import threading

    def elsewhere() -> None:
        with profiling.phase("grasp candidates"):
            clock.now += 5.0

    with profiling.profiling() as p:
        with profiling.phase("planning"):
            worker = threading.Thread(target=elsewhere)
            worker.start()
            worker.join()
            clock.now += 1.0
    assert dict(p.seconds) == {"planning": 6.0} and p.total == 6.0


def test_a_phases_median_call_includes_the_phases_inside_it_and_items_share_its_time(clock):
    with profiling.profiling() as p:
        for inner in (1.0, 3.0, 2.0):
            with profiling.phase("verification"):
                clock.now += 1.0
                with profiling.phase("search"):
                    clock.now += inner
        with profiling.phase("pose network"):
            profiling.count("pose network", 4)
            clock.now += 2.0
    assert p.median_ms("verification") == 3000.0  # calls of 2, 4 and 3 s, the search included
    assert p.median_ms("search") == 2000.0 and p.median_ms("IK") is None
    assert p.ms_per_item("pose network") == 500.0 and p.ms_per_item("search") is None
    assert p.as_dict()["phases"]["pose network"]["items"] == 4
    profiling.count("pose network", 3)  # outside a profile: nothing
    assert p.items["pose network"] == 4
