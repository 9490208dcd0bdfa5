"""Shared fixtures: headless rendering, one BLAS thread, the reference data beside the checkout."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest  # noqa: E402

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
MENAGERIE_ROOT = SHARED / "menagerie"


@pytest.fixture(scope="session")
def menagerie_root() -> Path:
    """The Menagerie checkout in ../shared; tests that need it skip where it is absent."""
    if not (MENAGERIE_ROOT / "franka_emika_panda" / "panda.xml").exists():
        pytest.skip(f"the Menagerie model is not at {MENAGERIE_ROOT}")
    os.environ["MENAGERIE_ROOT"] = str(MENAGERIE_ROOT)
    return MENAGERIE_ROOT


ROBOTS = ["embedded", "menagerie"]


@pytest.fixture(params=ROBOTS)
def robot(request) -> str:
    if request.param == "menagerie":
        request.getfixturevalue("menagerie_root")
    return request.param


@pytest.fixture(scope="session")
def tiny_bop(tmp_path_factory) -> Path:
    """A small rendered BOP dataset: 10 training and 3 validation frames."""
    from perception.data.generation import GenerationConfig, generate

    root = tmp_path_factory.mktemp("tiny_bop")
    generate(GenerationConfig(root, frames=10, seed=0, split="train", workers=2, progress=False))
    generate(GenerationConfig(root, frames=3, seed=1, split="val", workers=2, progress=False))
    return root


RENDERED_DATA = {"tiny_bop", "dataset"}  # fixtures that render data sets: seconds per frame


def pytest_collection_modifyitems(config, items):
    """Tests on rendered data sets are slow: `pytest -m "not slow"` leaves them out."""
    for item in items:
        if RENDERED_DATA & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
