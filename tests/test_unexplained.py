import numpy as np

from grasp_demo.planning import unexplained
from grasp_demo.planning.unexplained import UnexplainedConfig
from scenes.ycb_table import TABLE_X, TABLE_Y


def test_only_points_over_the_table_and_away_from_the_robots_base_count():
    top = 0.75
    pts = np.array(
        [
            [0.5, 0.0, top + 0.05],  # over the table: counts
            [0.5, 0.0, top + 0.005],  # the table itself (its noise)
            [1.5, 0.0, top + 0.05],  # past the table's edge
            [0.05, 0.0, top + 0.2],  # the robot's base
        ]
    )
    assert unexplained.over_table(pts, top, TABLE_X, TABLE_Y).tolist() == [1, 0, 0, 0]


def test_a_voxel_keeps_one_point():
    rng = np.random.default_rng(0)
    patch = rng.uniform(0.0, 0.0049, (500, 3))  # one 5 mm voxel
    far = patch + [0.1, 0.0, 0.0]
    kept = unexplained.voxel_downsample(np.vstack([patch, far]), 0.005)
    assert len(kept) == 2
    assert np.allclose(kept[0], patch[0]) and np.allclose(kept[1], far[0])


def test_points_near_a_posed_model_are_that_objects():
    model = np.array([[0.5, 0.0, 0.8], [0.52, 0.0, 0.8]])
    pts = np.array([[0.505, 0.0, 0.805], [0.6, 0.0, 0.8]])
    left = unexplained.unexplained_points(pts, [model], UnexplainedConfig(voxel=0.001))
    assert np.allclose(left, [[0.6, 0.0, 0.8]])
    assert len(unexplained.unexplained_points(pts, [], UnexplainedConfig(voxel=0.001))) == 2


def test_a_missed_detection_is_what_remains_unexplained():
    """A pile rendered by the real renderer, its masks the renderer's but for one object left
    out (a detection the network missed) and with no estimate: the points left unexplained lie
    on that object, and with every mask there are almost none."""
    from scenes import build_scene

    scene = build_scene("ycb_table", seed=8003, placement="pile")
    frame = scene.render()
    masks = {o.name: frame.segmentation == o.obj_id for o in frame.objects}
    posed = {
        o.name: scene.object(o.name).model.points @ o.model_to_world[:3, :3].T
        + o.model_to_world[:3, 3]
        for o in frame.objects
    }
    sizes = {k: m.sum() for k, m in masks.items()}
    missed = sorted(sizes, key=sizes.get)[len(sizes) // 2]  # a middling one in view

    def left_without(names: set[str]) -> np.ndarray:
        return unexplained.in_frame(
            frame,
            [m for k, m in masks.items() if k not in names],
            [p for k, p in posed.items() if k not in names],
            scene.table_top_z,
            TABLE_X,
            TABLE_Y,
        )

    everything = left_without(set())
    left = left_without({missed})
    assert len(everything) < 0.1 * len(left)
    near = np.linalg.norm(left[:, None] - posed[missed][None], axis=2).min(axis=1)
    assert len(left) > 20 and np.mean(near < 0.01) > 0.9


def test_a_posed_neighbour_keeps_what_the_camera_saw_off_its_estimate():
    """A neighbour whose pose is off by 10 cm: its obstacle is its model where the estimate
    puts it and the seen points the estimate leaves out, but not seen points on the target."""
    model = np.array([[0.5, 0.0, 0.8], [0.52, 0.0, 0.8]])
    target = np.array([[0.7, 0.0, 0.8]])
    seen = np.array([[0.505, 0.0, 0.8], [0.6, 0.0, 0.8], [0.702, 0.0, 0.8]])
    config = UnexplainedConfig(voxel=0.001)
    obstacle = unexplained.posed_neighbour(seen, model, target, config)
    assert np.allclose(obstacle, [*model, [0.6, 0.0, 0.8]])
    alone = unexplained.posed_neighbour(seen, model, None, config)
    assert np.allclose(alone, [*model, [0.6, 0.0, 0.8], [0.702, 0.0, 0.8]])
