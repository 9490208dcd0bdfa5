import numpy as np

from scenes.objects.texture import Paint, build_atlas, paint_cell


def test_paint_is_deterministic():
    p = Paint(base=(200, 30, 30), layout="wrap", text="SOUP", seed=4)
    assert np.array_equal(paint_cell(p, 128), paint_cell(p, 128))


def test_a_label_is_not_invariant_under_rotation_about_the_axis():
    img = paint_cell(Paint(base=(200, 30, 30), layout="wrap", text="SOUP", seed=4), 256).astype(int)
    # Wrapping u around a can: a turn by 90, 180 or 270 degrees rolls the image sideways.
    for shift in (64, 128, 192):
        assert np.abs(img - np.roll(img, shift, axis=1)).mean() > 10


def test_box_faces_all_differ():
    img = paint_cell(Paint(base=(230, 210, 60), layout="box", text="SUGAR", seed=3), 300)
    cells = [
        img[r * 150 : (r + 1) * 150, c * 100 : (c + 1) * 100].astype(int)
        for r in range(2)
        for c in range(3)
    ]
    for i in range(6):
        for j in range(i + 1, 6):
            assert np.abs(cells[i] - cells[j]).mean() > 5


def test_atlas_places_each_part_inside_its_own_cell():
    atlas = build_atlas([Paint(base=(k * 40, 0, 0)) for k in range(5)], size=300)
    assert atlas.grid == 3
    uv = np.array([[0.0, 0.0], [1.0, 1.0], [0.5, 0.5]])
    for k in range(5):
        placed = atlas.place(k, uv)
        col, row = k % 3, k // 3
        assert np.all((placed[:, 0] > col / 3) & (placed[:, 0] < (col + 1) / 3))
        assert np.all((1 - placed[:, 1] > row / 3) & (1 - placed[:, 1] < (row + 1) / 3))
