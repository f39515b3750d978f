"""The living room: contents, materials, and support surfaces that really hold objects."""

import colorsys

import mujoco
import numpy as np
import pfmf.sim.gl  # noqa: F401  (backend before mujoco renders)
import pytest
from pfmf.scenes.placement import support_grid
from pfmf.scenes.room import ROOM_SIZE_M, living_room, supports_of
from pfmf.scenes.viewpoints import VIEWPOINTS
from pfmf.sim.rig import RigConfig
from pfmf.sim.world import build_world

ROOM = living_room()
SUPPORTS = supports_of(ROOM)


@pytest.fixture(scope="module")
def world():
    return build_world(ROOM, rig=RigConfig(), T_world_rig=VIEWPOINTS[0].T_world_rig)


def test_room_is_deterministic():
    again = living_room()
    assert [b.name for b in again.bodies] == [b.name for b in ROOM.bodies]
    for a, b in zip(ROOM.textures, again.textures, strict=True):
        assert np.array_equal(a.rgb, b.rgb)


@pytest.mark.parametrize("body", ["room", "window", "sofa", "coffee_table", "tv_stand", "tv",
                                  "bookshelf", "books", "side_table", "rug", "pictures",
                                  "plant", "floor_lamp"])
def test_furniture_present(body):
    assert body in {b.name for b in ROOM.bodies}


def test_lamps_named():
    assert {lp.name for lp in ROOM.lamps} == {"ceiling_lamp_a", "ceiling_lamp_b",
                                              "floor_lamp", "window"}


@pytest.mark.parametrize("tex", ["tex_floor", "tex_wood_light", "tex_sofa", "tex_rug",
                                 "tex_wallpaper", "tex_painting_a"])
def test_textures_have_structure(tex):
    """Procedural textures are not flat colours: grey-level spread and some edges."""
    rgb = {t.name: t.rgb for t in ROOM.textures}[tex]
    assert rgb.dtype == np.uint8 and rgb.ndim == 3 and rgb.shape[2] == 3
    grey = rgb.astype(float).mean(axis=2)
    assert grey.std() > 4.0
    edges = max(np.abs(np.diff(grey, axis=a)).mean() for a in (0, 1))  # grain runs one way
    assert edges > 0.3


def test_every_material_has_a_valid_nir_albedo_and_textures_exist():
    tex = {t.name for t in ROOM.textures}
    for m in ROOM.materials:
        assert 0.0 < m.nir_albedo <= 1.0
        assert m.texture is None or m.texture in tex


def _hue_sat(rgba):
    h, _, s = colorsys.rgb_to_hls(*rgba[:3])
    return h * 360, s


@pytest.mark.parametrize("material,hue", [("mat_cushion_yellow", 50), ("mat_book_0", 0),
                                          ("mat_cushion_blue", 225), ("mat_pot_green", 145)])
def test_colour_distractors(material, hue):
    rgba = {m.name: m.rgba for m in ROOM.materials}[material]
    h, s = _hue_sat(rgba)
    assert min(abs(h - hue), 360 - abs(h - hue)) < 20 and s > 0.5


def test_white_ceramics_present():
    white = [g for b in ROOM.bodies for g in b.geoms if g.material == "mat_ceramic_white"]
    assert len(white) >= 3


def test_room_size_and_supports_inside():
    sx, sy, sz = ROOM_SIZE_M
    assert (sx, sy, sz) == (5.0, 4.0, 2.6)
    names = {s.name for s in SUPPORTS}
    for needed in ("coffee_table", "sofa_seat", "floor", "side_table", "shelf_0", "tv_stand_left"):
        assert needed in names
    for s in SUPPORTS:
        x0, y0, x1, y1 = s.rect
        assert -sx / 2 < x0 < x1 < sx / 2 and -sy / 2 < y0 < y1 < sy / 2 and 0 <= s.z < sz


@pytest.mark.parametrize("support", SUPPORTS, ids=[s.name for s in SUPPORTS])
def test_support_is_a_free_solid_surface(world, support):
    """A ray cast down from 4 cm above each grid point of the free area meets a colliding
    surface at the support's height: the surface exists and nothing stands on it."""
    m, d = world.model, world.data
    gid = np.zeros(1, np.int32)
    for p in support_grid(support, 14):
        start = p + [0, 0, 0.04]
        dist = mujoco.mj_ray(m, d, start, np.array([0.0, 0.0, -1.0]), None, 1, -1, gid)
        assert dist > 0, f"nothing below {p}"
        assert m.geom_contype[gid[0]] > 0, f"{m.geom(gid[0]).name} does not collide"
        assert abs((0.04 - dist) - 0.0) < 0.012, (
            f"{support.name}: surface at {start[2] - dist:.3f} m, expected {support.z} m "
            f"(hit {m.geom(gid[0]).name})")


@pytest.mark.parametrize("support", SUPPORTS, ids=[s.name for s in SUPPORTS])
def test_support_clearance_is_free(world, support):
    """A ray cast up from just above each grid point meets nothing before the clearance."""
    m, d = world.model, world.data
    gid = np.zeros(1, np.int32)
    for p in support_grid(support, 14):
        start = p + [0, 0, 0.005]
        dist = mujoco.mj_ray(m, d, start, np.array([0.0, 0.0, 1.0]), None, 1, -1, gid)
        assert dist < 0 or dist >= support.clearance - 0.005, (
            f"{support.name}: {m.geom(gid[0]).name} only {dist:.3f} m above {p}")
