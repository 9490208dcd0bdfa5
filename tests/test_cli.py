"""Every command reads its arguments before it imports what it runs with: `--help` and an
argument error load none of the heavy libraries (the time it takes is benchmarks/bench_cli.py's)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("scenes", "perception", "grasp_demo")
# What costs a command seconds to import on a 2-core machine; none is needed to read arguments.
HEAVY = ("torch", "mujoco", "rerun", "ray", "trimesh", "scipy", "cv2", "matplotlib", "mink")


def commands() -> list[str]:
    """Every module of the project run as `python -m MODULE`."""
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if 'if __name__ == "__main__":' in path.read_text():
                found.append(".".join(path.relative_to(ROOT).with_suffix("").parts))
    return found


PROBE = f"""
import json, runpy, sys
HEAVY = {HEAVY!r}
sys.argv = [sys.argv[1], *sys.argv[2:]]
try:
    runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
except SystemExit as exc:
    code = exc.code
else:
    code = 0
print(json.dumps({{"code": code, "heavy": [m for m in HEAVY if m in sys.modules]}}))
"""


def probe(module: str, *argv: str) -> tuple[dict, str]:
    out = subprocess.run(
        [sys.executable, "-c", PROBE, module, *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    return json.loads(out.stdout.strip().splitlines()[-1]), out.stderr


def test_the_commands_are_found():
    found = commands()
    assert {"grasp_demo.run", "perception.train", "scenes.show"} <= set(found)
    assert len(found) >= 20


@pytest.mark.parametrize("module", commands())
def test_help_loads_no_heavy_library(module):
    result, _ = probe(module, "--help")
    assert result["code"] == 0
    assert result["heavy"] == [], f"{module} --help imports {result['heavy']}"


@pytest.mark.parametrize("module", commands())
def test_an_argument_error_names_the_flag_before_anything_heavy_loads(module):
    result, err = probe(module, "--no-such-flag")
    assert result["code"] == 2
    # the unknown flag, or first the required ones missing
    assert "--no-such-flag" in err or "the following arguments are required: " in err
    assert result["heavy"] == [], f"{module} --no-such-flag imports {result['heavy']}"


def test_a_bad_value_names_the_flag_and_the_values_it_takes():
    _, err = probe("scenes.show", "--out", "x", "--placement", "heap")
    assert "argument --placement: invalid choice: 'heap'" in err and "'pile'" in err
    _, err = probe("grasp_demo.run", "--seed", "-1")
    assert "argument --seed" in err and "a whole number from 0 up" in err
    _, err = probe("perception.generate", "--frames", "2", "--out", "x", "--scene", "nope")
    assert "argument --scene: invalid choice: 'nope'" in err and "ycb_table" in err


def test_a_missing_grasp_experience_file_is_named_with_the_fix(tmp_path):
    result, err = probe("grasp_demo.evaluate", "--grasp-experience", str(tmp_path / "no.json"))
    assert result["code"] == 2 and result["heavy"] == []
    assert "argument --grasp-experience: no grasp experience at" in err
    assert "python -m grasp_demo.experience" in err and "'none'" in err
