"""The 18-object catalogue: closed outward meshes, sizes, tags backed by the textures and
colours, unique names per instance, compiling and resting in stock MuJoCo, the command."""

from __future__ import annotations

import colorsys
import json
import time
from collections import Counter

import numpy as np
import pytest
from pfmf.scenes.catalogue import OBJECT_NAMES, get_object
from pfmf.scenes.meshes import signed_volume, weld

from pfmf.errors import InputError, UnknownNameError

EXPECTED_NAMES = (
    "yellow_plush", "white_dish", "white_cup", "coffee_mug", "plastic_bottle", "soda_can",
    "cereal_box", "tea_box", "book", "bowl", "teapot", "toy_car", "ball", "tv_remote",
    "tissue_box", "shampoo_bottle", "rubber_duck", "flower_vase",
)
KNOWN_TAGS = {"textureless", "white", "colourful", "textured", "dark", "plush", "concave"}


@pytest.fixture(scope="module")
def assets():
    return {n: get_object(n) for n in OBJECT_NAMES}


def face_colours(asset) -> tuple[np.ndarray, np.ndarray]:
    """(F, 3) RGB in [0, 1] and (F,) area of every visual face: the material colour times
    its texture sampled at the face's mean UV (nearest texel)."""
    mats = {m.name: m for m in asset.materials}
    texs = {t.name: t.rgb for t in asset.textures}
    meshes = {m.name: m for m in asset.meshes}
    cols, areas = [], []
    for g in asset.geoms:
        if not g.visual:
            continue
        m, mat = meshes[g.mesh], mats[g.material]
        v, f = m.vertices, m.faces
        area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                    axis=1)
        col = np.broadcast_to(np.array(mat.rgba[:3]), (len(f), 3)).copy()
        if mat.texture is not None:
            img = texs[mat.texture]
            uv = m.texcoords[f].mean(axis=1)
            H, W = img.shape[:2]
            r = np.clip(np.round((1 - uv[:, 1]) * (H - 1)).astype(int), 0, H - 1)
            c = np.clip(np.round(uv[:, 0] * (W - 1)).astype(int), 0, W - 1)
            col *= img[r, c] / 255.0
        cols.append(col)
        areas.append(area)
    return np.concatenate(cols), np.concatenate(areas)


def mean_colour(asset) -> np.ndarray:
    """Area-weighted mean surface RGB in [0, 1]."""
    col, area = face_colours(asset)
    return (area[:, None] * col).sum(axis=0) / area.sum()


def mean_saturation(asset) -> float:
    """Area-weighted mean HSV saturation of the surface."""
    col, area = face_colours(asset)
    mx, mn = col.max(axis=1), col.min(axis=1)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0.0)
    return float((area * sat).sum() / area.sum())


def test_names_are_the_eighteen_in_order():
    assert OBJECT_NAMES == EXPECTED_NAMES


def test_unknown_name_lists_all_valid_names():
    with pytest.raises(UnknownNameError) as e:
        get_object("toaster")
    assert isinstance(e.value, KeyError) and isinstance(e.value, InputError)
    for n in OBJECT_NAMES:
        assert n in str(e.value)
    assert "toaster" in str(e.value)


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_meshes_closed_consistent_outward(assets, name):
    for m in assets[name].meshes:
        assert m.faces.dtype == np.int32 and m.faces.min() >= 0
        assert m.faces.max() < len(m.vertices)
        v, f = weld(m.vertices, m.faces)
        directed = Counter(map(tuple, np.concatenate([f[:, [0, 1]], f[:, [1, 2]],
                                                      f[:, [2, 0]]]).tolist()))
        assert max(directed.values()) == 1, f"{m.name}: an edge is walked twice one way"
        missing = [e for e in directed if (e[1], e[0]) not in directed]
        assert not missing, f"{m.name}: {len(missing)} boundary edges (not watertight)"
        assert signed_volume(v, f) > 0, f"{m.name}: normals point inwards"


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_size_rest_height_and_texcoords(assets, name):
    a = assets[name]
    allv = np.concatenate([m.vertices for m in a.meshes])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    assert np.allclose(a.size_m, hi - lo)
    assert np.allclose(0.5 * (lo + hi), 0, atol=1e-12)  # origin at the box centre
    assert a.rest_height_m == pytest.approx(lo[2])
    assert 0.05 <= a.size_m.max() <= 0.35 and a.size_m.min() >= 0.015
    assert 0.02 < a.mass_kg < 2.0
    for m in a.meshes:
        assert m.texcoords.shape == (len(m.vertices), 2)
        assert m.texcoords.min() >= 0.0 and m.texcoords.max() <= 1.0
    assert a.vertex_count == len(allv) and 200 <= a.vertex_count <= 20000


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_tags_are_backed_by_the_surfaces(assets, name):
    a = assets[name]
    assert set(a.tags) - KNOWN_TAGS <= {t for t in a.tags if t.startswith("similar_colour")}
    textured = [m for m in a.materials if m.texture is not None]
    if "textured" in a.tags:
        stds = [next(t.rgb for t in a.textures if t.name == m.texture).std() for m in textured]
        assert stds and max(stds) > 20, "a textured object needs a real pattern"
    if "textureless" in a.tags:
        assert not a.textures and not textured
    h, s, v = colorsys.rgb_to_hsv(*mean_colour(a))
    nir = {m.name: m.nir_albedo for m in a.materials}
    main_nir = nir[a.geoms[0].material]
    if "white" in a.tags:
        assert v > 0.75 and s < 0.25 and main_nir >= 0.7
    if "dark" in a.tags:
        assert v < 0.2 and main_nir <= 0.15
    if "colourful" in a.tags:
        assert mean_saturation(a) > 0.35
    assert all(0.0 <= x <= 1.0 for x in nir.values())


def test_catalogue_covers_the_papers_cases(assets):
    tags = Counter(t for a in assets.values() for t in a.tags)
    assert tags["textureless"] >= 2 and tags["white"] >= 2 and tags["dark"] >= 2
    assert tags["colourful"] >= 6 and tags["textured"] >= 6
    assert "plush" in assets["yellow_plush"].tags
    h, s, v = colorsys.rgb_to_hsv(*mean_colour(assets["yellow_plush"]))
    assert 40 / 360 < h < 65 / 360 and s > 0.5  # yellow
    assert {"white_dish", "white_cup"} <= {n for n, a in assets.items() if "textureless" in a.tags}
    assert sum(t.startswith("similar_colour_pair:") for t in tags) >= 4


PAIRS = (("yellow_plush", "rubber_duck"), ("white_dish", "white_cup"),
         ("coffee_mug", "tv_remote"), ("soda_can", "tea_box"),
         ("plastic_bottle", "shampoo_bottle"))


def test_pair_tags_are_exactly_the_designed_pairs(assets):
    tagged = {(n, t.split(":", 1)[1]) for n, a in assets.items() for t in a.tags
              if t.startswith("similar_colour_pair:")}
    assert tagged == set(PAIRS) | {(b, a) for a, b in PAIRS}


@pytest.mark.parametrize("name,other", PAIRS)
def test_similar_colour_pairs_are_similar(assets, name, other):
    ha, sa, va = colorsys.rgb_to_hsv(*mean_colour(assets[name]))
    hb, sb, vb = colorsys.rgb_to_hsv(*mean_colour(assets[other]))
    if min(sa, sb) > 0.25:  # chromatic pair: close hues
        dh = abs(ha - hb)
        assert min(dh, 1 - dh) < 25 / 360
    else:  # achromatic pair (white or dark): both so, and close in value
        assert max(sa, sb) < 0.3 and abs(va - vb) < 0.15


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_deterministic_and_fast(name):
    t0 = time.perf_counter()
    a = get_object(name)
    elapsed = time.perf_counter() - t0
    b = get_object(name)
    assert elapsed < 1.0
    for ma, mb in zip(a.meshes, b.meshes, strict=True):
        assert np.array_equal(ma.vertices, mb.vertices) and np.array_equal(ma.faces, mb.faces)
    for ta, tb in zip(a.textures, b.textures, strict=True):
        assert np.array_equal(ta.rgb, tb.rgb)
    assert a.to_dict() == b.to_dict()


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_two_instances_have_unique_names(assets, name):
    a = assets[name]
    w = a.world_fragment(1, (0, 0, 0.5)).merged(a.world_fragment(2, (1, 0, 0.5)))
    for kind in (w.meshes, w.textures, w.materials, w.bodies):
        names = [x.name for x in kind]
        assert len(names) == len(set(names))
    geoms = [g.name for b in w.bodies for g in b.geoms]
    assert len(geoms) == len(set(geoms))
    body = w.bodies[1]
    assert body.name == f"{name}_2" and body.instance == 2 and body.object_name == name
    assert body.free and body.pos == (1.0, 0.0, 0.5)
    mesh_names, mat_names = {m.name for m in w.meshes}, {m.name for m in w.materials}
    tex_names = {t.name for t in w.textures}
    for g in body.geoms:
        assert g.name.startswith(f"{name}_2.")
        if g.visual:
            assert g.type == "mesh" and g.mesh in mesh_names and not g.collide
            assert g.material in mat_names
        else:
            assert g.collide and g.density > 0
            assert g.type != "mesh" or g.mesh in mesh_names  # a convex part as its hull
    assert all(m.texture in tex_names for m in w.materials if m.texture)
    n_col = sum(not g.visual for g in body.geoms)
    assert n_col >= (5 if "concave" in a.tags else 1)
    with pytest.raises(InputError):
        a.body(0)


def _drop_world(asset):
    from pfmf.scenes.description import BodyDesc, GeomDesc, LampDesc, WorldDesc
    from pfmf.sim.rig import RigConfig
    from pfmf.sim.world import build_world

    floor = BodyDesc(name="floor", geoms=(GeomDesc(name="floor", type="plane",
                                                   size=(2.0, 2.0, 0.1)),))
    desc = WorldDesc(name="drop", bodies=(floor,),
                     lamps=(LampDesc(name="sun", pos=(0, 0, 3), directional=True),))
    desc = desc.merged(asset.world_fragment(1, (0, 0, 0.01 - asset.rest_height_m)))
    return build_world(desc, rig=RigConfig(), T_world_rig=np.eye(4))


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_fragment_compiles_and_rests_on_its_collision_pieces(assets, name):
    import mujoco

    a = assets[name]
    world = _drop_world(a)
    m, d = world.model, world.data
    body = m.body(f"{name}_1")
    # MuJoCo takes a colliding mesh's volume from its hull: within a few percent here
    assert m.body_mass[body.id] == pytest.approx(a.mass_kg, rel=0.05)
    assert world.instances == {1: name}
    for _ in range(int(1.5 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.linalg.norm(d.qvel[:6]) < 0.05  # at rest
    R = d.xmat[body.id].reshape(3, 3)
    assert R[2, 2] > 0.95, "tipped over: collision pieces do not match the shape"
    lowest = min(float((mm.vertices @ R.T + d.xpos[body.id])[:, 2].min()) for mm in a.meshes)
    assert abs(lowest) < 0.003, f"visual mesh floats or sinks by {lowest * 1000:.1f} mm"


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_any_pose_rests_on_collision_pieces_that_cover_the_mesh(assets, name):
    """Dropped lying or tilted, the visual mesh neither sinks into the floor nor floats:
    the hidden convex pieces follow the visible surface in every direction."""
    import mujoco

    a = assets[name]
    world = _drop_world(a)
    m, d = world.model, world.data
    body = m.body(f"{name}_1").id
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = rng.normal(size=4)
        world.set_body_pose(f"{name}_1", (0.0, 0.0, 0.02 + 0.5 * np.linalg.norm(a.size_m)), q)
        for _ in range(int(2.0 / m.opt.timestep)):
            mujoco.mj_step(m, d)
        R = d.xmat[body].reshape(3, 3)
        lowest = min(float((mm.vertices @ R.T + d.xpos[body])[:, 2].min()) for mm in a.meshes)
        assert -0.003 < lowest < 0.003, f"{name}: mesh {lowest * 1000:+.1f} mm from the floor"


def test_all_eighteen_share_one_world_and_its_xml_reloads():
    import mujoco
    from pfmf.scenes.catalogue import Catalogue
    from pfmf.scenes.description import LampDesc, WorldDesc
    from pfmf.sim.rig import RigConfig
    from pfmf.sim.world import build_world

    cat = Catalogue()
    assert cat.get("ball") is cat.get("ball")
    objs = cat.all()
    desc = WorldDesc(name="all", bodies=(), lamps=(LampDesc(name="sun", pos=(0, 0, 3)),))
    desc = desc.merged(*(a.world_fragment(i + 1, (0.5 * i, 0.0, 0.5))
                         for i, a in enumerate(objs)), name="all")
    world = build_world(desc, rig=RigConfig(), T_world_rig=np.eye(4))
    assert world.instances == {i + 1: n for i, n in enumerate(OBJECT_NAMES)}
    m = world.model
    assert m.nmesh == sum(len(a.meshes) for a in objs)
    assert m.ntex == sum(len(a.textures) for a in objs)
    per_geom = np.bincount(world.geom_instance, minlength=19)[1:]
    assert list(per_geom) == [len(a.geoms) for a in objs]
    again = mujoco.MjModel.from_xml_string(world.to_xml(), world.texture_files())
    assert (again.ngeom, again.nmesh, again.nbody) == (m.ngeom, m.nmesh, m.nbody)
    assert np.allclose(again.body_mass, m.body_mass)


def test_command_table_and_json(capsys):
    from pfmf.experiments.cli import main

    assert main(["objects"]) == 0
    out = capsys.readouterr().out
    for n in OBJECT_NAMES:
        assert n in out
    assert main(["objects", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == list(OBJECT_NAMES)
    for r in rows:
        assert {"tags", "vertices", "size_m", "rest_height_m", "materials"} <= set(r)
        assert len(r["size_m"]) == 3


@pytest.mark.slow
def test_contact_sheet_shows_every_object(tmp_path):
    from pfmf.experiments.commands.objects import render_contact_sheet

    assets = [get_object(n) for n in OBJECT_NAMES]
    sheet = render_contact_sheet(assets, tile_h=120, cols=6)
    th, tw = 120, 160
    floor = np.median(sheet.reshape(-1, 3), axis=0)
    for i, n in enumerate(OBJECT_NAMES):
        r, c = divmod(i, 6)
        tile = sheet[r * th + 24:(r + 1) * th, c * tw:(c + 1) * tw].astype(int)  # below label
        differs = np.abs(tile - floor).sum(axis=2) > 40
        assert 0.03 < differs.mean() < 0.8, f"{n}: object not visible in its tile"
