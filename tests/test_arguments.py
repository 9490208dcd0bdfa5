"""Arguments every command shares: a seed, an output folder; bad ones refused in one line that
names the flag and what it takes."""

import argparse
import subprocess
import sys

import pytest

from scenes.arguments import seed
from scenes.outputs import refuse_overwrite


@pytest.mark.parametrize("text", ["-1", "one", "2.5"])
def test_a_bad_seed_is_refused_naming_what_a_seed_is(text):
    with pytest.raises(argparse.ArgumentTypeError, match="whole number from 0"):
        seed(text)


def test_a_seed_is_a_whole_number_from_zero():
    assert seed("0") == 0 and seed("4000") == 4000


def test_an_output_that_is_a_file_is_refused(tmp_path, capsys):
    path = tmp_path / "report.txt"
    path.write_text("mine")
    assert refuse_overwrite(path, ("rgb.png",), force=True)
    assert "is a file, not a folder" in capsys.readouterr().err
    assert path.read_text() == "mine"
    assert not refuse_overwrite(tmp_path / "new", ("rgb.png",), force=False)


@pytest.mark.parametrize(
    "args",
    [["--seed", "-1", "--out", "OUT"], ["--out", "FILE"]],
)
def test_scenes_show_answers_bad_input_in_one_line(tmp_path, args):
    (tmp_path / "FILE").write_text("mine")
    args = [str(tmp_path / a) if a in ("OUT", "FILE") else a for a in args]
    out = subprocess.run(
        [sys.executable, "-m", "scenes.show", *args], capture_output=True, text=True
    )
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert "--seed" in last or "is a file, not a folder" in last, out.stderr
    assert (tmp_path / "FILE").read_text() == "mine"
