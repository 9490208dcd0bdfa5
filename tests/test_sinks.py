"""The recording options follow rerun's script helpers; the defaults suit a machine without a
display (a file, never overwritten)."""

import argparse
from pathlib import Path

import pytest

from grasp_demo.recording import options, sinks
from grasp_demo.run import recording_options


def _options(argv, default=Path("recordings/x.rrd")):
    p = argparse.ArgumentParser()
    options.add_arguments(p)
    return recording_options(p.parse_args(argv), default)


def test_the_options_are_reruns_script_options_and_more():
    import rerun as rr

    theirs, ours = argparse.ArgumentParser(), argparse.ArgumentParser()
    rr.script_add_args(theirs)
    options.add_arguments(ours)
    dests = {a.dest for a in ours._actions}
    assert {a.dest for a in theirs._actions} <= dests


def test_rerun_script_options():
    assert _options([]) == options.RecordingOptions(save=Path("recordings/x.rrd"))
    assert _options(["--save", "a.rrd"]).save == Path("a.rrd")
    assert _options(["--record", "a.rrd"]).save == Path("a.rrd")  # the older name
    assert _options(["--spawn"]).spawn
    assert _options(["--connect"]).connect == ""
    assert _options(["--connect", "--url", "rerun+http://host:9876/proxy"]).connect.endswith(
        "proxy"
    )
    assert not _options(["--no-record"]).enabled
    assert _options(["--headless"]) == _options([])


@pytest.mark.parametrize(
    "argv", [["--serve"], ["--stdout"], ["--headless", "--spawn"], ["--no-record", "--save", "a"]]
)
def test_contradictions_are_named(argv):
    with pytest.raises(ValueError, match="--"):
        _options(argv)


def test_an_existing_file_is_never_overwritten(tmp_path):
    path = tmp_path / "mine.rrd"
    path.write_bytes(b"a user's recording")
    with pytest.raises(FileExistsError, match="mine.rrd exists"):
        sinks.open_stream(options.RecordingOptions(save=path), "test")
    assert path.read_bytes() == b"a user's recording"
