"""Every relative link and image in the README and the docs points at a file the repository
holds (a fresh clone shows every picture it links)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
PAGES.append(ROOT / "perception" / "weights" / "MODEL_CARD.md")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # code is not a link
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+://|#|mailto:", t)]


def _tracked() -> set[Path] | None:
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return None  # not a git checkout: existence is all that can be checked
    return {(ROOT / p).resolve() for p in out.decode().split("\0") if p}


def test_the_link_finder_sees_links_and_images(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("![a](x.png) [b](d/y.md#part) [c](https://e.org) `[d](z)`\n```\n[e](q)\n```")
    assert _links(page) == ["x.png", "d/y.md#part", "z"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_image_exists_in_the_repository(page):
    tracked = _tracked()
    missing = []
    for target in _links(page):
        path = (page.parent / target.split("#")[0]).resolve()
        # A folder is no page: a link to one shows a listing at best, nothing in a viewer.
        if not path.is_file() or (tracked is not None and path not in tracked):
            missing.append(target)
    assert not missing, f"{page.relative_to(ROOT)} links to what the repository lacks: {missing}"
