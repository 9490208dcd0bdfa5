"""The embedded object set: one procedural proxy per YCB-Video object.

Each proxy is built from its published size and shape out of textured parts
(`geometry`), centred on its bounding box with z up. Hollow and concave
objects (bowl, mug, pitcher, clamps, scissors) get collision models of several
convex pieces, never one hull. Same inputs, same meshes: nothing here is random
except the seeded texture marks.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from scenes.objects import geometry as g
from scenes.objects.model import ObjectModel, sample_surface_points
from scenes.objects.registry import ObjectInfo, get_object
from scenes.objects.texture import Paint, build_atlas

RIM = 0.002  # rounded rim of cans and boxes' labels, metres
WALL = 0.004  # wall thickness of hollow objects


def _can(radius: float, height: float, paint: Paint, segments: int = 48) -> g.Part:
    h = height / 2
    profile = [
        (0, 0, -h),
        (radius - RIM, radius - RIM, -h),
        (radius, radius, -h + RIM),
        (radius, radius, h - RIM),
        (radius - RIM, radius - RIM, h),
        (0, 0, h),
    ]
    return g.loft(profile, paint, segments=segments)


def _shell(
    outer: list[tuple[float, float]], thickness: float, paint: Paint, sectors: int = 12
) -> g.Part:
    """An open-topped shell of revolution: `outer` runs (r, z) from the base to the rim.

    Visual: outer surface, rim, inner surface and inner floor in one loft.
    Collision: a floor disc plus, for every wall segment, a ring of convex wedges.
    """
    outer = [(float(r), float(z)) for r, z in outer]
    inner = [(r - thickness, z) for r, z in outer]
    inner[0] = (inner[0][0], outer[0][1] + thickness)
    z0 = outer[0][1]
    rows = [(0.0, 0.0, z0)]
    rows += [(r, r, z) for r, z in outer]
    rows += [(r, r, z) for r, z in reversed(inner)]
    rows += [(0.0, 0.0, z0 + thickness)]
    part = g.loft(rows, paint, convex=False)
    floor = [(0.0, z0), (outer[0][0], z0), (inner[0][0], z0 + thickness), (0.0, z0 + thickness)]
    hulls = g.revolve_sectors(floor, 1, samples=24)
    for k in range(len(outer) - 1):
        quad = [outer[k], outer[k + 1], inner[k + 1], inner[k]]
        hulls += g.revolve_sectors(quad, sectors)
    part.hulls = hulls
    return part


def _handle(
    attach_x: float, reach: float, z_low: float, z_high: float, radius: float, paint: Paint
) -> g.Part:
    """A D-shaped handle in the x-z plane from (attach_x, z_high) out to attach_x + reach."""
    zc, half = (z_low + z_high) / 2, (z_high - z_low) / 2
    a = np.linspace(np.pi / 2, -np.pi / 2, 17)
    path = np.stack([attach_x + reach * np.cos(a), np.zeros_like(a), zc + half * np.sin(a)], axis=1)
    return g.tube(path, radius, paint, segments=12, pieces=6)


def _wrap(base, text, bands=(), text_colour=(255, 255, 255), seed=0) -> Paint:
    return Paint(
        base=base, layout="wrap", text=text, bands=bands, text_colour=text_colour, seed=seed
    )


def _box_paint(base, text, text_colour=(255, 255, 255), seed=0, marks=True) -> Paint:
    return Paint(
        base=base, layout="box", text=text, text_colour=text_colour, seed=seed, marks=marks
    )


def _plain(base, seed=0, marks=False, grain=False) -> Paint:
    return Paint(base=base, layout="plain", marks=marks, grain=grain, seed=seed)


# --- one builder per shape family -------------------------------------------------------


def build_can(info: ObjectInfo) -> list[g.Part]:
    x, _, z = info.size_m
    paints = {
        "002_master_chef_can": _wrap(
            (30, 70, 160),
            "MASTER CHEF",
            ((0.0, 0.12, (200, 200, 210)), (0.88, 1.0, (200, 200, 210))),
            seed=1,
        ),
        "005_tomato_soup_can": _wrap(
            (200, 30, 30),
            "TOMATO SOUP",
            ((0.0, 0.45, (235, 235, 230)), (0.92, 1.0, (190, 190, 200))),
            (230, 180, 40),
            seed=4,
        ),
        "007_tuna_fish_can": _wrap(
            (190, 190, 200), "TUNA", ((0.25, 0.75, (40, 90, 170)),), (250, 220, 60), seed=6
        ),
    }
    return [_can(x / 2, z, paints[info.name])]


def build_box(info: ObjectInfo) -> list[g.Part]:
    paints = {
        "003_cracker_box": _box_paint((200, 30, 30), "CRACKER", (250, 220, 60), seed=2),
        "004_sugar_box": _box_paint((230, 210, 60), "SUGAR", (40, 60, 160), seed=3),
        "008_pudding_box": _box_paint((120, 70, 40), "PUDDING", (250, 250, 250), seed=7),
        "009_gelatin_box": _box_paint((200, 40, 90), "JELLO", (250, 250, 250), seed=8),
        # Symmetric objects: no print that would make their symmetric poses distinguishable.
        "036_wood_block": Paint(base=(190, 150, 100), layout="plain", marks=False, grain=True),
        "061_foam_brick": _plain((210, 60, 50)),
    }
    return [g.box(info.size_m, paints[info.name])]


def build_rounded_box(info: ObjectInfo) -> list[g.Part]:
    x, y, z = info.size_m
    paint = _wrap(
        (40, 80, 170),
        "SPAM",
        ((0.0, 0.1, (190, 190, 200)), (0.9, 1.0, (190, 190, 200))),
        (250, 220, 60),
        seed=9,
    )
    h = z / 2
    sx, sy = x / 2, y / 2
    rim = RIM / max(sx, 1e-9)
    profile = [
        (0, 0, -h),
        (sx * (1 - rim), sy * (1 - rim), -h),
        (sx, sy, -h + RIM),
        (sx, sy, h - RIM),
        (sx * (1 - rim), sy * (1 - rim), h),
        (0, 0, h),
    ]
    return [g.loft(profile, paint, section=g.superellipse(5.0))]


def build_bottle(info: ObjectInfo) -> list[g.Part]:
    x, y, z = info.size_m
    if info.name == "006_mustard_bottle":
        body_paint = _wrap(
            (240, 200, 30), "MUSTARD", ((0.3, 0.6, (250, 250, 240)),), (200, 30, 30), seed=5
        )
        cap_paint = _plain((220, 40, 30), seed=15, marks=True)
        body_frac, neck_r, cap_r = 0.72, 0.012, 0.014
    else:
        body_paint = _wrap(
            (245, 245, 245), "BLEACH", ((0.25, 0.65, (40, 110, 200)),), (250, 250, 250), seed=12
        )
        cap_paint = _plain((40, 110, 200), seed=22, marks=True)
        body_frac, neck_r, cap_r = 0.8, 0.014, 0.017
    h = z / 2
    sx, sy = x / 2, y / 2
    cap_h = 0.12 * z
    body_top = -h + body_frac * z
    neck_top = h - cap_h
    profile = [
        (0, 0, -h),
        (sx * 0.95, sy * 0.95, -h),
        (sx, sy, -h + RIM),
        (sx, sy, body_top),
        (sx * 0.7, sy * 0.7, body_top + 0.5 * (neck_top - body_top)),
        (neck_r, neck_r, neck_top),
        (0, 0, neck_top),
    ]
    # Scale the section per row so that the neck is round while the body is flat.
    body = g.loft([(p[0], p[1], p[2]) for p in profile], body_paint, section=g.superellipse(3.0))
    cap = _can(cap_r, cap_h, cap_paint, segments=32).transformed(
        g.rigid(translation=(0, 0, neck_top + cap_h / 2))
    )
    return [body, cap]


def build_banana(info: ObjectInfo) -> list[g.Part]:
    _, length, thick = info.size_m
    sagitta = 0.02
    tip = 0.25  # tip radius as a share of the mid radius
    # A circular arc through the two tips and a point `sagitta` off their chord.
    half = length / 2 - tip * thick / 2
    radius = (half**2 + sagitta**2) / (2 * sagitta)
    span = np.arcsin(half / radius)
    a = np.linspace(-span, span, 25)
    path = np.stack([radius * np.cos(a) - radius + sagitta / 2, radius * np.sin(a), 0 * a], axis=1)
    s = np.linspace(0, 1, len(a))
    r = thick / 2 * np.clip(np.sin(np.pi * s) ** 0.4, tip, 1.0)
    paint = Paint(
        base=(235, 205, 60),
        layout="wrap",
        bands=((0.0, 0.04, (90, 70, 30)), (0.96, 1.0, (60, 90, 40))),
        text="",
        text_colour=(120, 90, 40),
        seed=10,
    )
    return [g.tube(path, r, paint, segments=20, pieces=6)]


def build_pitcher(info: ObjectInfo) -> list[g.Part]:
    x, _, z = info.size_m
    R, h = x / 2, z / 2
    paint = _wrap((60, 130, 200), "PITCHER", text_colour=(250, 250, 250), seed=11)
    body = _shell([(R * 0.9, -h), (R, -h + 0.03), (R, h)], WALL, paint)
    handle = _handle(R - 0.004, 0.045, -h + 0.05, h - 0.03, 0.008, _plain((40, 90, 160), 31, True))
    spout = g.hull(
        np.array(
            [
                [-R + 0.01, -0.018, h - 0.04],
                [-R + 0.01, 0.018, h - 0.04],
                [-R - 0.02, -0.012, h],
                [-R - 0.02, 0.012, h],
                [-R + 0.004, -0.02, h],
                [-R + 0.004, 0.02, h],
            ]
        ),
        _plain((60, 130, 200), 32, True),
    )
    return [body, handle, spout]


def build_bowl(info: ObjectInfo) -> list[g.Part]:
    x, _, z = info.size_m
    R, h = x / 2, z / 2
    base = 0.045
    a = np.linspace(0, np.pi / 2, 6)
    # Quarter ellipse from the foot (base, -h) to the rim (R, h).
    outer = [(base + (R - base) * np.sin(t), -h + z * (1 - np.cos(t))) for t in a]
    return [_shell(outer, WALL, _plain((200, 50, 40)), sectors=12)]


def build_mug(info: ObjectInfo) -> list[g.Part]:
    x, _, z = info.size_m
    R, h = x / 2, z / 2
    paint = _wrap((230, 230, 225), "MUG", ((0.7, 0.85, (200, 40, 40)),), (30, 30, 30), seed=14)
    body = _shell([(R * 0.92, -h), (R, -h + 0.01), (R, h)], WALL, paint)
    handle = _handle(R - 0.004, 0.03, -h + 0.015, h - 0.012, 0.0065, _plain((230, 230, 225), 33))
    return [body, handle]


def build_drill(info: ObjectInfo) -> list[g.Part]:
    x, y, z = info.size_m
    t, hy, hz = x / 2, y / 2, z / 2
    dark, teal = (50, 50, 55), (30, 150, 150)
    rot_y = Rotation.from_euler("x", -90, degrees=True).as_matrix()  # loft z -> object +y
    barrel_len = y - 0.03
    barrel = g.loft(
        [
            (0, 0, -barrel_len / 2),
            (t, 0.038, -barrel_len / 2 + 0.004),
            (t, 0.038, barrel_len / 2 - 0.004),
            (0, 0, barrel_len / 2),
        ],
        Paint(base=teal, layout="wrap", text="DRILL", text_colour=(250, 250, 250), seed=15),
        section=g.superellipse(3.0),
        segments=32,
    ).transformed(g.rigid(rot_y, (0, -hy + barrel_len / 2, hz - 0.038)))
    chuck = _can(0.014, 0.03, _plain(dark, 35, True), segments=24).transformed(
        g.rigid(rot_y, (0, hy - 0.015, hz - 0.04))
    )
    grip = g.hull(
        np.array(
            [
                [sx * 0.017, yy, zz]
                for sx in (-1, 1)
                for yy, zz in (
                    (-0.055, -hz + 0.04),
                    (-0.02, -hz + 0.04),
                    (-0.035, hz - 0.06),
                    (0.005, hz - 0.06),
                )
            ]
        ),
        _plain(dark, 36, True),
    )
    battery = g.box((x, 0.10, 0.045), _box_paint(dark, "20V", (250, 200, 40), seed=37)).transformed(
        g.rigid(translation=(0, -0.035, -hz + 0.0225))
    )
    return [barrel, chuck, grip, battery]


def build_scissors(info: ObjectInfo) -> list[g.Part]:
    x, y, z = info.size_m
    hy, hz = y / 2, z / 2
    steel, handle = (190, 190, 200), (230, 110, 30)
    blade_t = 0.0015
    parts = []
    for side, tip_x in ((-1, -0.003), (1, 0.003)):
        pts = [
            [side * 0.008, 0.0, -blade_t + side * blade_t],
            [tip_x, hy, side * blade_t],
            [-side * 0.004, 0.0, side * blade_t],
            [side * 0.004, hy - 0.03, side * blade_t],
        ]
        pts += [[px, py, pz + blade_t] for px, py, pz in pts]
        parts.append(g.hull(np.array(pts), _plain(steel, 40 + side, True)))
    # Two finger loops of different sizes: the pose of a scissors is not symmetric.
    for side, (rx, ry) in ((-1, (0.021, 0.028)), (1, (0.017, 0.024))):
        cx = side * (x / 2 - hz / 2 - rx)
        cy = -hy + hz / 2 + ry
        a = np.linspace(0, 2 * np.pi, 33)
        path = np.stack([cx + rx * np.cos(a), cy + ry * np.sin(a), 0 * a], axis=1)
        loop = g.tube(
            path, hz, _plain(handle, 42 + side, True), segments=10, pieces=8, scale=(0.5, 1.0)
        )
        parts.append(loop)
        neck = np.array([[cx * 0.4, cy + ry, -0.004], [side * 0.004, 0.0, -0.004]])
        parts.append(
            g.tube(np.linspace(neck[0], neck[1], 5), 0.005, _plain(handle, 44 + side), segments=10)
        )
    return parts


def build_marker(info: ObjectInfo) -> list[g.Part]:
    x, _, z = info.size_m
    r, h = x / 2, z / 2
    cap_h = 0.035
    body = _can(
        r,
        z - cap_h,
        _wrap((245, 245, 245), "EXPO", ((0.85, 1.0, (20, 20, 20)),), (20, 20, 20), seed=18),
        segments=24,
    )
    body = body.transformed(g.rigid(translation=(0, 0, -cap_h / 2)))
    cap = _can(r * 0.98, cap_h, _plain((20, 20, 20), 48, True), segments=24).transformed(
        g.rigid(translation=(0, 0, h - cap_h / 2))
    )
    return [body, cap]


def build_clamp(info: ObjectInfo) -> list[g.Part]:
    x, y, z = info.size_m
    hx, hy, hz = x / 2, y / 2, z / 2
    orange, black = (240, 120, 20), (30, 30, 30)
    parts = []
    pivot_y = hy * 0.15
    for side in (-1, 1):
        # Handle: from the pivot out to the splayed end, a flat slab.
        t = 0.010
        handle = np.array(
            [
                [side * 0.004, pivot_y, 0],
                [side * (hx - 0.015), -hy, 0],
                [side * hx, -hy + 0.025, 0],
                [side * 0.018, pivot_y + 0.005, 0],
            ]
        )
        slab = np.vstack([handle + [0, 0, -t], handle + [0, 0, t]])
        parts.append(g.hull(slab, _plain(orange, 50 + side)))
        jaw = np.array(
            [
                [side * 0.004, pivot_y, 0],
                [side * 0.02, pivot_y, 0],
                [side * 0.008, hy, 0],
                [side * 0.002, hy, 0],
            ]
        )
        parts.append(
            g.hull(np.vstack([jaw + [0, 0, -hz], jaw + [0, 0, hz]]), _plain(black, 52 + side))
        )
    spring = _can(0.012, z * 0.9, _plain((120, 120, 120), 54), segments=20).transformed(
        g.rigid(translation=(0, pivot_y, 0))
    )
    parts.append(spring)
    return parts


BUILDERS: dict[str, Callable[[ObjectInfo], list[g.Part]]] = {
    "cylinder": build_can,
    "box": build_box,
    "rounded_box": build_rounded_box,
    "bottle": build_bottle,
    "banana": build_banana,
    "pitcher": build_pitcher,
    "bowl": build_bowl,
    "mug": build_mug,
    "drill": build_drill,
    "scissors": build_scissors,
    "marker": build_marker,
    "clamp": build_clamp,
}


def assemble(info: ObjectInfo, parts: list[g.Part], texture_size: int = 512) -> ObjectModel:
    """Merge parts into one textured mesh centred on its bounding box."""
    atlas = build_atlas([p.paint for p in parts], size=texture_size)
    verts, faces, uvs, offset = [], [], [], 0
    for k, part in enumerate(parts):
        verts.append(part.vertices)
        faces.append(part.faces + offset)
        uvs.append(atlas.place(k, part.uv))
        offset += len(part.vertices)
    vertices = np.vstack(verts)
    centre = (vertices.min(axis=0) + vertices.max(axis=0)) / 2
    vertices = vertices - centre
    faces_all = np.vstack(faces)
    return ObjectModel(
        info=info,
        vertices=vertices,
        faces=faces_all,
        uv=np.vstack(uvs),
        texture=atlas.image,
        collision=[h - centre for p in parts for h in p.hulls],
        points=sample_surface_points(vertices, faces_all, seed=info.id),
    )


def build_object(key: str | int) -> ObjectModel:
    """The procedural proxy of one YCB-Video object."""
    info = get_object(key)
    return assemble(info, BUILDERS[info.shape](info))
