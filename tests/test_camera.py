import mujoco
import numpy as np
import pytest

from scenes.camera import CameraIntrinsics, add_camera, look_at

OFF_CENTRE = CameraIntrinsics(width=640, height=480, fx=600.0, fy=630.0, cx=331.0, cy=228.0)


def _render_sphere(intr: CameraIntrinsics, cam_to_world: np.ndarray, point: np.ndarray):
    spec = mujoco.MjSpec()
    spec.stat.extent = 2.0
    spec.visual.global_.offwidth, spec.visual.global_.offheight = intr.width, intr.height
    body = spec.worldbody.add_body(pos=point.tolist())
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], contype=0, conaffinity=0)
    add_camera(spec.worldbody, "c", cam_to_world, intr)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, intr.height, intr.width) as r:
        r.update_scene(data, "c")
        r.enable_segmentation_rendering()
        seg = r.render()[..., 0]
        r.disable_segmentation_rendering()
        r.enable_depth_rendering()
        depth = r.render()
    return seg == 0, depth


@pytest.mark.parametrize("intr", [OFF_CENTRE, CameraIntrinsics.realsense_d435()])
def test_rendered_camera_has_exactly_these_intrinsics(intr):
    cam = look_at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0])
    point = np.array([0.06, 0.05, 0.02])
    mask, depth = _render_sphere(intr, cam, point)
    ys, xs = np.nonzero(mask)
    centre_cam = np.linalg.inv(cam)[:3] @ np.append(point, 1)
    expected = intr.project(centre_cam[None])[0]
    # A sphere's image is an ellipse whose centroid sits within a few hundredths of a pixel
    # of the projected centre this close to the axis.
    assert xs.mean() == pytest.approx(expected[0], abs=0.15)
    assert ys.mean() == pytest.approx(expected[1], abs=0.15)
    # Back-projecting depth lands on the sphere's surface.
    pts = intr.backproject(depth)[mask]
    radius = np.linalg.norm(pts - centre_cam, axis=1)
    assert np.abs(radius - 0.01).max() < 2e-4


@pytest.mark.slow
def test_project_inverts_backproject():
    intr = OFF_CENTRE
    depth = np.full((intr.height, intr.width), 0.9, np.float32)
    pts = intr.backproject(depth)
    uv = intr.project(pts.reshape(-1, 3))
    v, u = np.indices(depth.shape)
    assert uv == pytest.approx(np.stack([u.ravel(), v.ravel()], 1), abs=1e-9)


def test_look_at_points_z_at_the_target_with_y_down():
    pose = look_at([1.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    assert pose[:3, 2] == pytest.approx(np.array([-1, 0, -1]) / np.sqrt(2))
    assert pose[2, 1] < 0  # image "down" points down in the world
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
