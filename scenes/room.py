"""The living room: a cluttered 5 x 4 x 2.6 m room built from primitives with procedural
textures, and the support surfaces on which target objects are placed.

World axes: x east, y north, z up; the floor is z = 0, the room spans x in [-2.5, 2.5],
y in [-2, 2]. The sofa stands against the west wall facing the TV on the east wall; the
coffee table and rug lie between them; the bookshelf stands against the north wall; the
window is in the south wall. Distractors share colours with targets: a yellow cushion
(yellow plush), white ceramics (dish, cup, vase), a red book (soda can, red objects),
a blue cushion and a green pot.

The procedural textures and the materials (and the book colours) are in
``scenes/room_textures.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pfmf.scenes.description import BodyDesc, GeomDesc, LampDesc, WorldDesc
from pfmf.scenes.room_textures import _BOOK_COLOURS, _materials, _textures

ROOM_SIZE_M = (5.0, 4.0, 2.6)
"""Room extents (x, y, z), metres."""


@dataclass(frozen=True)
class Support:
    """A horizontal rectangle on which objects may be put down."""

    name: str
    """Support name (``coffee_table``, ``shelf_2``, ``floor``...)."""
    z: float
    """Height of the surface, metres."""
    rect: tuple[float, float, float, float]
    """Free area (x_min, y_min, x_max, y_max), metres."""
    clearance: float = 1.0
    """Free height above the surface (to the shelf or TV above), metres."""

    def to_dict(self) -> dict:
        return {"name": self.name, "z": self.z, "rect": list(self.rect),
                "clearance": self.clearance}

    @staticmethod
    def from_dict(d: dict) -> Support:
        return Support(str(d["name"]), float(d["z"]), tuple(float(v) for v in d["rect"]),
                       float(d.get("clearance", 1.0)))


def supports_of(desc: WorldDesc) -> tuple[Support, ...]:
    """The support surfaces recorded in a world's ``info["supports"]``."""
    return tuple(Support.from_dict(d) for d in desc.info.get("supports", ()))


# ----------------------------------------------------------------------------- furniture
class _Body:
    """Collects the geoms of one fixed body under unique names."""

    def __init__(self, name: str, colours: dict[str, tuple]):
        self.name = name
        self.colours = colours
        self.geoms: list[GeomDesc] = []

    def box(self, half, pos, material=None, *, rgba=None, collide=True, quat=(1, 0, 0, 0)):
        self._add("box", tuple(half), pos, material, rgba, collide, quat)

    def cyl(self, r, half_h, pos, material=None, *, rgba=None, collide=True, quat=(1, 0, 0, 0)):
        self._add("cylinder", (r, half_h, 0.0), pos, material, rgba, collide, quat)

    def ell(self, half, pos, material=None, *, collide=False, quat=(1, 0, 0, 0)):
        self._add("ellipsoid", tuple(half), pos, material, None, collide, quat)

    def _add(self, type_, size, pos, material, rgba, collide, quat):
        g = GeomDesc(
            name=f"{self.name}_{len(self.geoms)}", type=type_, size=tuple(float(s) for s in size),
            pos=tuple(float(p) for p in pos), quat=tuple(float(q) for q in quat),
            material=material, collide=collide,
            # MuJoCo lets a geom's own rgba override its material's: keep them equal
            rgba=rgba or self.colours.get(material, (0.7, 0.7, 0.7, 1.0)),
        )
        self.geoms.append(g)

    def desc(self) -> BodyDesc:
        return BodyDesc(name=self.name, geoms=tuple(self.geoms))


def _quat_z(deg: float) -> tuple[float, float, float, float]:
    h = np.radians(deg) / 2
    return (float(np.cos(h)), 0.0, 0.0, float(np.sin(h)))


def _shell(col: dict) -> list[_Body]:
    """Floor, walls with a window opening, ceiling with lamp fixtures."""
    sx, sy, sz = ROOM_SIZE_M[0] / 2, ROOM_SIZE_M[1] / 2, ROOM_SIZE_M[2]
    t = 0.05
    room = _Body("room", col)
    room.box((sx, sy, t), (0, 0, -t), "mat_floor")
    room.box((sx, sy, t), (0, 0, sz + t), "mat_ceiling")
    room.box((t, sy, sz / 2), (-sx - t, 0, sz / 2), "mat_wall")
    room.box((t, sy, sz / 2), (sx + t, 0, sz / 2), "mat_wall")
    room.box((sx, t, sz / 2), (0, sy + t, sz / 2), "mat_wall")
    # south wall with a window x in [-0.3, 1.5], z in [0.85, 2.1]
    wx0, wx1, wz0, wz1 = -0.3, 1.5, 0.85, 2.1
    room.box(((wx0 + sx) / 2, t, sz / 2), ((wx0 - sx) / 2, -sy - t, sz / 2), "mat_wall")
    room.box(((sx - wx1) / 2, t, sz / 2), ((sx + wx1) / 2, -sy - t, sz / 2), "mat_wall")
    room.box(((wx1 - wx0) / 2, t, wz0 / 2), ((wx0 + wx1) / 2, -sy - t, wz0 / 2), "mat_wall")
    room.box(((wx1 - wx0) / 2, t, (sz - wz1) / 2), ((wx0 + wx1) / 2, -sy - t, (sz + wz1) / 2), "mat_wall")
    win = _Body("window", col)
    win.box(((wx1 - wx0) / 2, 0.01, (wz1 - wz0) / 2), ((wx0 + wx1) / 2, -sy - 0.06, (wz0 + wz1) / 2), "mat_window")
    for x in (wx0, (wx0 + wx1) / 2, wx1):  # mullions
        win.box((0.03, 0.04, (wz1 - wz0) / 2), (x, -sy - 0.02, (wz0 + wz1) / 2), "mat_ceiling")
    for z in (wz0, wz1):
        win.box(((wx1 - wx0) / 2 + 0.03, 0.06, 0.03), ((wx0 + wx1) / 2, -sy + 0.0, z), "mat_ceiling")
    for x, y in _CEILING_LAMPS:
        win.cyl(0.2, 0.02, (x, y, sz - 0.02), "mat_lampshade", collide=False)
    return [room, win]


_CEILING_LAMPS = ((-1.1, 0.0), (1.2, 0.2))
"""(x, y) of the two ceiling lamps, metres."""


def _sofa_and_table(sup: list[Support], col: dict) -> list[_Body]:
    sofa = _Body("sofa", col)
    x0, x1, y0, y1 = -2.45, -1.6, -1.05, 1.05
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    sofa.box(((x1 - x0) / 2, (y1 - y0) / 2, 0.12), (cx, cy, 0.18), "mat_sofa")  # base
    sofa.box((0.1, (y1 - y0) / 2, 0.3), (x0 + 0.1, cy, 0.5), "mat_sofa")  # back
    for y in (y0 + 0.1, y1 - 0.1):  # arms
        sofa.box(((x1 - x0) / 2, 0.1, 0.15), (cx, y, 0.45), "mat_sofa")
    for i, y in enumerate((-0.46, 0.46)):  # seat cushions
        sofa.box((0.33, 0.44, 0.06), (-1.93, y, 0.36), "mat_sofa", quat=_quat_z(1.5 * (i - 0.5)))
    sofa.box((0.08, 0.3, 0.2), (-2.18, -0.5, 0.62), "mat_cushion_cream", quat=(0.985, 0, -0.17, 0))
    sofa.box((0.08, 0.3, 0.2), (-2.18, 0.45, 0.62), "mat_cushion_cream", quat=(0.985, 0, -0.17, 0))
    sofa.box((0.06, 0.19, 0.17), (-2.08, -0.78, 0.58), "mat_cushion_yellow", quat=(0.97, 0.1, -0.2, 0))
    sofa.box((0.06, 0.18, 0.16), (-2.1, 0.8, 0.57), "mat_cushion_blue", quat=(0.97, -0.1, -0.2, 0))
    sup.append(Support("sofa_seat", 0.42, (-2.0, -0.55, -1.7, 0.55)))
    table = _Body("coffee_table", col)
    tx, ty, hx, hy, h = -0.75, 0.0, 0.4, 0.6, 0.45
    table.box((hx, hy, 0.025), (tx, ty, h - 0.025), "mat_wood_light")
    table.box((hx - 0.05, hy - 0.05, 0.012), (tx, ty, 0.14), "mat_wood_light")  # lower shelf
    for sx_ in (-1, 1):
        for sy_ in (-1, 1):
            table.box((0.025, 0.025, (h - 0.05) / 2), (tx + sx_ * (hx - 0.05), ty + sy_ * (hy - 0.05), (h - 0.05) / 2), "mat_wood_dark")
    # table decor: a white plate and a green glass-like vase (distractors)
    table.cyl(0.11, 0.008, (tx + 0.22, ty + 0.44, h + 0.008), "mat_ceramic_white")
    table.cyl(0.045, 0.09, (tx - 0.26, ty + 0.47, h + 0.09), "mat_pot_green")
    sup.append(Support("coffee_table", h, (tx - hx + 0.06, ty - hy + 0.06, tx + hx - 0.06, ty + 0.29)))
    # the lower shelf, half hidden under the top
    sup.append(Support("coffee_table_shelf", 0.152, (tx - hx + 0.1, ty - hy + 0.1, tx + hx - 0.1, ty + hy - 0.1), clearance=0.24))
    rug = _Body("rug", col)
    rug.box((1.1, 1.5, 0.005), (-0.6, 0.0, 0.005), "mat_rug")
    return [sofa, table, rug]


def _media_wall(sup: list[Support], col: dict) -> list[_Body]:
    stand = _Body("tv_stand", col)
    sx0, sx1, sy0, sy1, h = 2.02, 2.48, -0.95, 0.95, 0.5
    stand.box(((sx1 - sx0) / 2, (sy1 - sy0) / 2, h / 2), ((sx0 + sx1) / 2, 0, h / 2), "mat_wood_dark")
    tv = _Body("tv", col)
    tv.box((0.1, 0.15, 0.01), (2.3, 0, h + 0.01), "mat_black_plastic")
    tv.box((0.015, 0.03, 0.12), (2.32, 0, h + 0.13), "mat_black_plastic")
    tv.box((0.03, 0.62, 0.36), (2.33, 0, h + 0.55), "mat_black_plastic")
    tv.box((0.004, 0.59, 0.33), (2.298, 0, h + 0.55), "mat_tv_screen", collide=False)
    # beside the TV's foot, under its panel; the vase and the speaker stand at the ends
    sup.append(Support("tv_stand_left", h, (sx0 + 0.05, -0.68, sx1 - 0.06, -0.2), clearance=0.18))
    sup.append(Support("tv_stand_right", h, (sx0 + 0.05, 0.2, sx1 - 0.06, 0.68), clearance=0.18))
    # a white ceramic vase and a black speaker on the stand
    tv.cyl(0.06, 0.13, (2.25, -0.8, h + 0.13), "mat_ceramic_white")
    tv.box((0.07, 0.07, 0.15), (2.3, 0.8, h + 0.15), "mat_black_plastic")
    plant = _Body("plant", col)
    plant.cyl(0.17, 0.2, (2.2, 1.65, 0.2), "mat_pot_green")
    plant.cyl(0.16, 0.01, (2.2, 1.65, 0.39), "mat_soil", collide=False)
    rng = np.random.default_rng(7)  # fixed leaf layout
    for _ in range(16):
        a, el = rng.uniform(0, 2 * np.pi), rng.uniform(0.3, 1.2)
        r = rng.uniform(0.12, 0.3)
        p = (2.2 + r * np.cos(a) * np.cos(el), 1.65 + r * np.sin(a) * np.cos(el), 0.45 + r * np.sin(el) + 0.2)
        q = (np.cos(a / 2), 0.0, np.sin(el / 2) * 0.7, np.sin(a / 2))
        plant.ell((0.16, 0.05, 0.012), p, "mat_leaf", quat=tuple(np.asarray(q) / np.linalg.norm(q)))
    return [stand, tv, plant]


def _shelf_and_side(sup: list[Support], col: dict) -> list[_Body]:
    shelf = _Body("bookshelf", col)
    x0, x1, y0, y1, top = 0.1, 1.3, 1.62, 1.98, 1.9
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    for x in (x0 + 0.015, x1 - 0.015):
        shelf.box((0.015, (y1 - y0) / 2, top / 2), (x, cy, top / 2), "mat_wood_light")
    shelf.box(((x1 - x0) / 2, 0.01, top / 2), (cx, y1 - 0.01, top / 2), "mat_wood_light")
    levels = (0.06, 0.46, 0.86, 1.26, top - 0.02)
    for z in levels:
        shelf.box(((x1 - x0) / 2 - 0.03, (y1 - y0) / 2 - 0.01, 0.015), (cx, cy - 0.01, z - 0.015), "mat_wood_light")
    books = _Body("books", col)
    rng = np.random.default_rng(11)  # fixed book layout
    for k, z in enumerate(levels[:-1]):
        # books fill one end of each shelf, the other end is free for objects
        left = k % 2 == 0
        x = x0 + 0.04 if left else x1 - 0.04
        step = 1 if left else -1
        for j in range(int(rng.integers(7, 11))):
            w, hh = rng.uniform(0.02, 0.045), rng.uniform(0.2, 0.32) / 2
            d = rng.uniform(0.13, 0.15)
            colour = (j * 3 + k) % len(_BOOK_COLOURS)
            books.box((w / 2, d, hh), (x + step * w / 2, y1 - 0.03 - d, z + hh), f"mat_book_{colour}")
            x += step * (w + 0.002)
        if k == 1:  # a lying stack and a white bowl
            for j in range(3):
                books.box((0.1, 0.14, 0.015), (x + step * 0.12, y1 - 0.18, z + 0.015 + j * 0.03), f"mat_book_{(j + 5) % 8}", quat=_quat_z(8 * j))
            x += step * 0.24
        if k == 2:
            books.cyl(0.07, 0.035, (x + step * 0.1, y1 - 0.18, z + 0.035), "mat_ceramic_white")
            x += step * 0.18
        lo, hi = (x + 0.02, x1 - 0.05) if left else (x0 + 0.05, x - 0.02)
        sup.append(Support(f"shelf_{k}", z, (lo, y0 + 0.01, hi, y1 - 0.03), clearance=0.36))
    sup.append(Support("shelf_top", levels[-1], (x0 + 0.05, y0 + 0.04, x1 - 0.05, y1 - 0.05), clearance=0.6))
    side = _Body("side_table", col)
    sxc, syc, h = -2.15, 1.55, 0.55
    side.cyl(0.25, 0.015, (sxc, syc, h - 0.015), "mat_wood_dark")
    side.cyl(0.03, (h - 0.03) / 2, (sxc, syc, (h - 0.03) / 2), "mat_metal")
    side.cyl(0.18, 0.01, (sxc, syc, 0.01), "mat_metal")
    sup.append(Support("side_table", h, (sxc - 0.15, syc - 0.15, sxc + 0.15, syc + 0.15)))
    lamp = _Body("floor_lamp", col)
    lamp.cyl(0.16, 0.01, (-2.2, -1.6, 0.01), "mat_metal")
    lamp.cyl(0.015, 0.75, (-2.2, -1.6, 0.76), "mat_metal")
    lamp.cyl(0.2, 0.16, (-2.2, -1.6, 1.6), "mat_lampshade", collide=False)
    art = _Body("pictures", col)
    art.box((0.012, 0.45, 0.3), (-2.49, 0.0, 1.5), "mat_frame", collide=False)
    art.box((0.004, 0.42, 0.27), (-2.475, 0.0, 1.5), "mat_painting_a", collide=False)
    art.box((0.3, 0.012, 0.38), (-1.0, 1.99, 1.5), "mat_frame", collide=False)
    art.box((0.27, 0.004, 0.35), (-1.0, 1.975, 1.5), "mat_painting_b", collide=False)
    sup.append(Support("floor", 0.01, (-0.25, -1.6, 1.8, 1.4)))
    return [shelf, books, side, lamp, art]


def _lamps() -> tuple[LampDesc, ...]:
    (ax, ay), (bx, by) = _CEILING_LAMPS
    h = ROOM_SIZE_M[2] - 0.08
    return (
        LampDesc("ceiling_lamp_a", (ax, ay, h), (0, 0, -1), cutoff_deg=75, diffuse=(0.55, 0.53, 0.5), attenuation=(0.6, 0.15, 0.0)),
        LampDesc("ceiling_lamp_b", (bx, by, h), (0, 0, -1), cutoff_deg=75, diffuse=(0.55, 0.53, 0.5), attenuation=(0.6, 0.15, 0.0)),
        LampDesc("floor_lamp", (-2.2, -1.6, 1.45), (0.5, 0.6, -0.6), cutoff_deg=70, diffuse=(0.45, 0.38, 0.28), attenuation=(0.5, 0.3, 0.0)),
        LampDesc("window", (0.6, -1.9, 2.0), (0.15, 0.6, -0.55), directional=True, diffuse=(0.3, 0.32, 0.35)),
    )


def living_room() -> WorldDesc:
    """The living room (no target objects). ``info["supports"]`` lists the free support
    surfaces as ``{"name", "z", "rect": [x_min, y_min, x_max, y_max]}`` (metres)."""
    sup: list[Support] = []
    materials = _materials()
    col = {m.name: m.rgba for m in materials}
    bodies = [*_shell(col), *_sofa_and_table(sup, col), *_media_wall(sup, col),
              *_shelf_and_side(sup, col)]
    return WorldDesc(
        name="living_room",
        bodies=tuple(b.desc() for b in bodies),
        lamps=_lamps(),
        textures=_textures(),
        materials=materials,
        extent=7.0,
        background_rgb=(0.0, 0.0, 0.0),
        info={"supports": [s.to_dict() for s in sup], "room_size_m": list(ROOM_SIZE_M)},
    )
