"""Procedural meshes and textures: closed, consistently oriented, exact volumes, UV layout."""

from __future__ import annotations

from collections import Counter

import cv2
import numpy as np
import pytest
from pfmf.scenes import textures as tx
from pfmf.scenes.meshes import (
    box_side_u,
    concat,
    ellipsoid,
    loft,
    revolve,
    rotation,
    rounded_box,
    signed_volume,
    tube,
    weld,
)


def edge_problems(faces: np.ndarray) -> tuple[int, int]:
    """(undirected edges not used by exactly two faces, directed edges used twice): both 0
    for a closed, consistently oriented surface. Brute force with a Counter."""
    directed = Counter()
    for a, b, c in faces.tolist():
        for e in ((a, b), (b, c), (c, a)):
            directed[e] += 1
    undirected = Counter()
    for (a, b), n in directed.items():
        undirected[(min(a, b), max(a, b))] += n
    return (sum(1 for n in undirected.values() if n != 2),
            sum(1 for n in directed.values() if n > 1))


def closed_ok(mesh) -> float:
    v, f = weld(mesh.vertices, mesh.faces)
    assert edge_problems(f) == (0, 0)
    a, b, c = (v[f[:, k]] for k in range(3))
    assert np.all(np.linalg.norm(np.cross(b - a, c - a), axis=1) > 0), "degenerate triangle"
    assert mesh.texcoords.shape == (len(mesh.vertices), 2)
    assert mesh.texcoords.min() >= 0 and mesh.texcoords.max() <= 1
    return signed_volume(v, f)


@pytest.mark.parametrize("segments", [3, 7, 48])
def test_revolved_cylinder_volume_is_the_prism_volume(segments):
    r, h = 0.03, 0.1
    vol = closed_ok(revolve(np.array([[r, 0.0], [r, h]]), segments=segments))
    polygon_area = 0.5 * segments * r * r * np.sin(2 * np.pi / segments)  # regular n-gon
    assert vol == pytest.approx(polygon_area * h, rel=1e-12)


def test_revolved_cup_shell_is_closed_with_positive_volume():
    prof = np.array([[0, 0], [0.04, 0], [0.045, 0.1], [0.042, 0.1], [0.037, 0.005],
                     [0, 0.005]])
    vol = closed_ok(revolve(prof, segments=32))
    solid = closed_ok(revolve(np.array([[0, 0], [0.04, 0], [0.045, 0.1], [0, 0.1]]),
                              segments=32))
    assert 0 < vol < 0.3 * solid


def test_ellipsoid_volume_converges_to_the_formula():
    a, b, c = 0.03, 0.05, 0.07
    exact = 4 / 3 * np.pi * a * b * c
    coarse = closed_ok(ellipsoid((a, b, c), segments=16, rings=8))
    fine = closed_ok(ellipsoid((a, b, c), segments=64, rings=32))
    assert coarse < fine < exact  # inscribed polyhedra grow towards the ellipsoid
    assert fine == pytest.approx(exact, rel=0.01)


def test_sharp_box_volume_and_outward_faces():
    m = rounded_box((0.2, 0.1, 0.3), corner_radius=0.0, bevel=0.0)
    assert closed_ok(m) == pytest.approx(0.2 * 0.1 * 0.3, rel=1e-12)
    v, f = weld(m.vertices, m.faces)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    centroid_dir = v[f].mean(axis=1)  # box centred on the origin: convex, so outward
    assert np.all(np.einsum("ij,ij->i", n, centroid_dir) > 0)


@pytest.mark.parametrize("radius,bevel", [(0.01, 0.005), (0.002, 0.0015), (0.015, 0.007),
                                          (0.0, 0.004)])
def test_rounded_box_lies_between_inner_and_outer_boxes(radius, bevel):
    size = (0.2, 0.1, 0.05)
    vol = closed_ok(rounded_box(size, corner_radius=radius, bevel=bevel, cap_band=0.2))
    r = max(radius, bevel)
    inner = (size[0] - 2 * r) * (size[1] - 2 * r) * (size[2] - 2 * bevel)
    assert inner < vol < np.prod(size)


def test_box_side_u_matches_the_vertices_of_each_flat_face():
    size, r = (0.2, 0.1, 0.3), 0.01
    m = rounded_box(size, corner_radius=r, bevel=0.005, cap_band=0.1)
    v, uv = m.vertices, m.texcoords
    side = (uv[:, 1] > 0.1 + 1e-9) & (uv[:, 1] < 0.9 - 1e-9)  # side band, not the caps
    layout = box_side_u(size, r)
    for key, axis, sign in (("+x", 0, 1), ("+y", 1, 1), ("-x", 0, -1), ("-y", 1, -1)):
        other = 1 - axis
        on_face = side & np.isclose(sign * v[:, axis], size[axis] / 2) & (
            np.abs(v[:, other]) < size[other] / 2 - r - 1e-9)
        on_face |= side & np.isclose(sign * v[:, axis], size[axis] / 2) & np.isclose(
            np.abs(v[:, other]), size[other] / 2 - r)
        assert on_face.sum() >= 2
        u0, u1 = layout[key]
        u = uv[on_face, 0]
        u = np.where(u < 1e-9, 1.0, u)  # the seam: the wrap starts and ends at one point
        assert np.all((u >= u0 - 1e-9) & (u <= u1 + 1e-9)), key


def test_tube_volume_is_close_to_pi_r2_length():
    t = np.linspace(0, np.pi, 40)
    R, r = 0.1, 0.01
    path = np.column_stack([R * np.cos(t), np.zeros_like(t), R * np.sin(t)])
    vol = closed_ok(tube(path, r, segments=24))
    assert vol == pytest.approx(np.pi * r * r * np.pi * R, rel=0.03)


def test_loft_of_squares_is_a_prism_and_rotation_keeps_it_closed():
    sq = np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], float) * 0.05
    rings = np.stack([np.column_stack([sq, np.full(4, z)]) for z in (0.0, 0.02, 0.07)])
    m = loft(rings)
    assert closed_ok(m) == pytest.approx(0.1 * 0.1 * 0.07, rel=1e-12)
    R = rotation((1, 2, 3), 0.7)
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1)
    moved = m.transformed(R, (1.0, 2.0, 3.0))
    assert closed_ok(moved) == pytest.approx(0.1 * 0.1 * 0.07, rel=1e-9)


def test_concat_offsets_indices():
    a = ellipsoid((0.01, 0.01, 0.01), segments=8, rings=4)
    b = a.transformed(t=(0.1, 0, 0))
    m = concat([a, b])
    assert m.faces.max() == len(m.vertices) - 1
    assert closed_ok(m) == pytest.approx(2 * closed_ok(a))


def test_uv_rect_follows_the_opengl_convention():
    rows, cols = tx.uv_rect((100, 200), 0.0, 0.9, 0.5, 1.0)  # top strip of the left half
    assert (rows.start, rows.stop, cols.start, cols.stop) == (0, 10, 0, 100)
    img = tx.solid((100, 200), (0, 0, 0))
    tx.fill(img, (0.5, 0.0, 1.0, 0.25), (1, 0, 0))  # bottom-right quarter-height strip
    assert img[99, 199, 0] == 255 and img[0, 199, 0] == 0 and img[99, 0, 0] == 0


def test_periodic_noise_has_no_seam():
    n = tx.periodic_noise((128, 128), rng=np.random.default_rng(3), beta=2.0)
    inner = np.abs(np.diff(n, axis=1)).mean()
    seam = np.abs(n[:, 0] - n[:, -1]).mean()  # wrapping neighbours
    assert seam < 2 * inner
    again = tx.periodic_noise((128, 128), rng=np.random.default_rng(3), beta=2.0)
    assert np.array_equal(n, again)


def test_text_marks_paint_within_their_box():
    img = tx.solid((128, 256), (1, 1, 1))
    tx.small_print(img, (0.1, 0.1, 0.6, 0.5), (0, 0, 0), rng=np.random.default_rng(0))
    ink = img[..., 0] < 128
    ys, xs = np.nonzero(ink)
    assert ink.sum() > 200
    assert xs.min() >= int(0.1 * 256) - 2 and xs.max() <= int(0.6 * 256) + 2
    assert ys.min() >= int(0.5 * 128) - 4 and ys.max() <= int(0.9 * 128) + 4


@pytest.mark.parametrize("maker", ["fur", "fabric", "wood"])
def test_material_noise_keeps_the_hue(maker):
    colour = (0.96, 0.78, 0.12)
    img = getattr(tx, maker)((64, 64), colour, rng=np.random.default_rng(1))
    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)
    ref = cv2.cvtColor(tx.solid((1, 1), colour), cv2.COLOR_RGB2HSV)[0, 0]
    assert abs(int(np.median(hsv[..., 0])) - int(ref[0])) <= 3
    assert img.std() > 3  # it is a texture, not a flat colour
