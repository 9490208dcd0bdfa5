import mujoco
import numpy as np

from scenes.camera import CameraIntrinsics, add_camera, look_at
from scenes.rendering import FrameRenderer

INTR = CameraIntrinsics(width=160, height=120, fx=150.0, fy=150.0, cx=80.0, cy=60.0)


def _three_boxes() -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Three overlapping boxes on a plane, seen from above at an angle."""
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = INTR.width, INTR.height
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
    for k, x in enumerate((-0.06, 0.0, 0.07)):
        body = spec.worldbody.add_body(pos=[x, 0.02 * k, 0.03 + 0.02 * k])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.04, 0.03, 0.03 + 0.02 * k])
    cam_to_world = look_at([0.25, -0.3, 0.45], [0.0, 0.0, 0.03])
    add_camera(spec.worldbody, "c", cam_to_world, INTR)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def test_depth_and_segmentation_from_one_pass_are_the_two_passes_bit_for_bit():
    model, data = _three_boxes()
    instances = np.arange(model.ngeom)  # the plane 0 (background), the boxes 1, 2, 3
    renderer = FrameRenderer(model, "c", INTR, instances)
    try:
        renderer.update(data)
        depth, seg = renderer.depth(), renderer.segmentation()
        depth1, seg1 = renderer.depth_and_segmentation()
        rgb, depth3, seg3 = renderer.render(data)
    finally:
        renderer.close()
    assert set(np.unique(seg)) == {0, 1, 2, 3}  # every box seen, some in front of others
    np.testing.assert_array_equal(depth1, depth)
    np.testing.assert_array_equal(seg1, seg)
    np.testing.assert_array_equal(depth3, depth)
    np.testing.assert_array_equal(seg3, seg)
    assert rgb.shape == (INTR.height, INTR.width, 3) and rgb.std() > 0  # colours, not ids
