"""What a killed writer left is cleaned up; what a running one writes is not touched; the command a
report records runs again."""

import os
import subprocess
import sys

from scenes.outputs import remove_stale_temporaries


def test_only_a_dead_writers_temporaries_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    stale = tmp_path / f".last.pt.tmp{dead}"
    stale.write_bytes(b"half")
    (tmp_path / f"cache_x.tmp{dead}").mkdir()
    mine = tmp_path / f".last.pt.tmp{os.getpid()}"
    mine.write_bytes(b"being written")
    other = tmp_path / ".best.pt.tmp1"  # another file's, and pid 1 runs
    other.write_bytes(b"x")
    assert remove_stale_temporaries(tmp_path, ".last.pt") == [stale]
    assert remove_stale_temporaries(tmp_path, "cache_x") == [tmp_path / f"cache_x.tmp{dead}"]
    assert mine.exists() and other.exists() and not stale.exists()


def test_a_module_run_is_recorded_as_python_m(monkeypatch):
    """`python -m grasp_demo.evaluate` runs with argv[0] the file's path on this machine; the
    report records the module, so the command runs again from any checkout."""
    import types

    from scenes.outputs import command_line

    main = types.ModuleType("__main__")
    main.__spec__ = types.SimpleNamespace(name="grasp_demo.evaluate")
    monkeypatch.setitem(sys.modules, "__main__", main)
    argv = ["/tmp/copy/grasp_demo/evaluate.py", "--out", "a dir", "--seed", "7000"]
    assert command_line(argv) == "python -m grasp_demo.evaluate --out 'a dir' --seed 7000"
    main.__spec__ = None
    assert command_line(["tool.py", "--x"]) == "tool.py --x"
