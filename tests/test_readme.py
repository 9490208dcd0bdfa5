"""CI runs exactly the README's set-up and test commands."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commands_after(marker: str, text: str) -> str:
    lines = text.splitlines()
    return lines[lines.index(marker) + 1].strip()


def test_ci_runs_the_readme_commands():
    ci = (ROOT / ".ci/run").read_text()
    readme = (ROOT / "README.md").read_text()
    setup = _commands_after("# README: set-up", ci)
    tests = _commands_after("# README: tests", ci)
    assert f"```bash\n{setup}\n```" in readme
    assert f"```bash\n{tests}\n```" in readme
