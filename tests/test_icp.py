import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from perception.geometry import metrics
from perception.geometry.icp import PointToPlaneIcp, cube_rotations
from scenes.objects.procedural import build_object


def _box_model():
    mesh = trimesh.creation.box((0.06, 0.1, 0.16))
    pts, faces = trimesh.sample.sample_surface(mesh, 3000, seed=0)
    return np.asarray(pts), np.asarray(mesh.face_normals[faces])


def test_cube_rotations():
    rots = cube_rotations()
    assert len(rots) == 24
    assert len({r.tobytes() for r in rots}) == 24
    assert all(np.isclose(np.linalg.det(r), 1) for r in rots)


def test_converges_from_a_perturbed_pose():
    pts, normals = _box_model()
    R = Rotation.from_euler("xyz", [20, -30, 45], degrees=True).as_matrix()
    t = np.array([0.05, -0.02, 0.9])
    visible = pts[pts @ R.T[:, 2] < 0.01][:800]  # roughly the side facing the camera
    observed = visible @ R.T + t
    icp = PointToPlaneIcp(pts, normals)
    R0 = Rotation.from_rotvec([0.1, 0.05, -0.1]).as_matrix() @ R
    res = icp.refine(observed, R0, t + [0.01, -0.01, 0.01])
    assert metrics.add(res.R, res.t, R, t, pts) < 0.002
    assert res.fitness > 0.9


def test_coarse_start_finds_a_textureless_box_up_to_its_symmetry():
    model = build_object("061_foam_brick")
    mesh = trimesh.Trimesh(model.vertices, model.faces, process=False)
    pts, faces = trimesh.sample.sample_surface(mesh, 3000, seed=1)
    normals = mesh.face_normals[faces]
    R = Rotation.from_euler("xyz", [10, 70, 20], degrees=True).as_matrix()
    t = np.array([0.0, 0.0, 1.0])
    cam_side = (pts @ R.T)[:, 2] < 0.0
    observed = pts[cam_side] @ R.T + t
    res = PointToPlaneIcp(np.asarray(pts), np.asarray(normals)).from_coarse(observed)
    assert metrics.adds(res.R, res.t, R, t, np.asarray(pts)) < 0.003
