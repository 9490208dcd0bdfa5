"""Shared fixtures: headless rendering, one BLAS thread, the reference data beside the checkout."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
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
CRACKER = "003_cracker_box"
MASTER_CHEF = "002_master_chef_can"


def _resting_scene(hand: str, name: str, quat):
    """`name` alone on the table in the middle of the workspace, turned by `quat` (w, x, y, z)
    from its model frame, lowered onto the table and at rest; the Panda carries `hand`."""
    import mujoco

    from scenes import build_scene

    scene = build_scene("ycb_table", seed=1, objects=(name,), hand=hand)
    obj = scene.objects[0]
    joint = scene.data.joint(obj.names.joint)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.array(quat, float))
    lowest = (np.vstack(obj.model.collision) @ rot.reshape(3, 3).T)[:, 2].min()
    joint.qpos[:] = [0.5, 0.0, scene.table_top_z - lowest + 0.001, *quat]
    joint.qvel[:] = 0
    mujoco.mj_step(scene.model, scene.data, nstep=250)
    return scene


def _flat_box_scene(hand: str):
    """The cracker box lying on its widest face (15.8 x 21 cm: wider than the Franka hand's 8 cm
    both ways); model x (6 cm thick) to the vertical."""
    c = np.cos(np.pi / 4)
    return _resting_scene(hand, CRACKER, [c, 0, c, 0])


def _lying_can_scene(hand: str):
    """The master chef can (10.2 cm across: wider than the Franka hand) lying on its side, its
    axis (model z) horizontal."""
    c = np.cos(np.pi / 4)
    return _resting_scene(hand, MASTER_CHEF, [c, c, 0, 0])


@pytest.fixture
def flat_box_scene():
    """A function of the hand: the cracker box lying flat, wider than the Franka hand."""
    return _flat_box_scene


@pytest.fixture
def lying_can_scene():
    """A function of the hand: the master chef can lying on its side."""
    return _lying_can_scene


@pytest.fixture
def resting_scene():
    """A function of the hand, the object's name and its turn (w, x, y, z): that object alone
    at rest in the middle of the workspace."""
    return _resting_scene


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


@pytest.fixture
def closed_port() -> int:
    """A local TCP port nothing listens on: bound, read and closed again."""
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]
