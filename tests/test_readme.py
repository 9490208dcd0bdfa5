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


def test_the_readme_is_a_guide_not_a_history():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200, f"{len(lines)} lines: move detail and history to docs/"
    results = lines[lines.index("## Results") :]
    rows = [x for x in results[: results.index("## Dependencies")] if x.startswith("| ")]
    assert len(rows) - 1 <= 12  # the header row aside
