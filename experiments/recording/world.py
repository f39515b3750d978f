"""The static room in a recording: the primitives of a ``WorldDesc`` as rerun shapes.

Fixed bodies only (free bodies, i.e. the objects, move during a run). Boxes, ellipsoids,
spheres and cylinders are logged as ``Boxes3D`` / ``Ellipsoids3D`` / ``Cylinders3D`` under
``world/room/...`` with ``static=True``; a geom's colour is its material's (times the mean
colour of its texture). Shell pieces (floor, walls, ceiling: a half-extent above
``shell_half_m``; and thin plates over 1 x 1 m such as wall segments and window panes) are
drawn as wireframes so the 3D view can see into the room.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import rerun as rr
from pfmf.scenes.description import WorldDesc

ROOM = "world/room"
#: MuJoCo geom types drawn here -> entity name.
_KINDS = {"box": "boxes", "ellipsoid": "ellipsoids", "sphere": "ellipsoids",
          "cylinder": "cylinders"}


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions (MuJoCo order)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate the 3-vector ``v`` by the unit (w, x, y, z) quaternion ``q``."""
    w, u = q[0], np.asarray(q[1:])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _colours(desc: WorldDesc) -> dict[str, np.ndarray]:
    tex = {t.name: np.asarray(t.rgb, np.float64).reshape(-1, 3).mean(axis=0) / 255.0
           for t in desc.textures}
    out = {}
    for m in desc.materials:
        rgba = np.asarray(m.rgba, np.float64)
        if m.texture in tex:
            rgba = rgba * np.append(tex[m.texture], 1.0)
        out[m.name] = rgba
    return out


def world_primitives(desc: WorldDesc, *, shell_half_m: float = 1.2) -> dict[str, dict]:
    """Entity name -> arrays (centres (M, 3), quats xyzw (M, 4), sizes, RGBA u8, shell (M,))."""
    colours = _colours(desc)
    acc: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for body in desc.bodies:
        if body.free:
            continue
        qb = np.asarray(body.quat, np.float64)
        qb = qb / np.linalg.norm(qb)
        pb = np.asarray(body.pos, np.float64)
        for g in body.geoms:
            kind = _KINDS.get(g.type)
            if kind is None or not g.visual:
                continue
            q = quat_mul(qb, np.asarray(g.quat, np.float64) / np.linalg.norm(g.quat))
            size = np.asarray(g.size, np.float64)
            if g.type == "sphere":
                size = np.full(3, size[0])
            elif g.type == "cylinder":
                size = size[:2]  # radius, half-length
            rgba = colours.get(g.material, np.asarray(g.rgba, np.float64))
            a = acc[kind]
            a["centres"].append(pb + quat_rotate(qb, np.asarray(g.pos, np.float64)))
            a["quats_xyzw"].append(np.array([q[1], q[2], q[3], q[0]]))
            a["sizes"].append(size)
            a["rgba"].append(np.round(np.clip(rgba, 0, 1) * 255).astype(np.uint8))
            extents = np.sort(size if g.type != "cylinder" else size[[0, 0, 1]])
            a["shell"].append(bool(extents[-1] > shell_half_m  # floor, walls, ceiling
                                   or (extents[0] < 0.05 and extents[1] > 0.5)))  # panes
            a["names"].append(g.name)
    return {k: {f: (v if f == "names" else np.asarray(v)) for f, v in a.items()}
            for k, a in acc.items()}


def log_world(rec: rr.RecordingStream, desc: WorldDesc, *, shell_half_m: float = 1.2) -> int:
    """Log the fixed geometry of ``desc`` statically under ``world/room``; returns the count."""
    n = 0
    for kind, a in world_primitives(desc, shell_half_m=shell_half_m).items():
        for part, sel in (("solid", ~a["shell"]), ("shell", a["shell"])):
            if not sel.any():
                continue
            fill = rr.components.FillMode.MajorWireframe if part == "shell" else \
                rr.components.FillMode.Solid
            common = {"centers": a["centres"][sel], "quaternions": a["quats_xyzw"][sel],
                      "colors": a["rgba"][sel], "fill_mode": fill}
            if kind == "boxes":
                shape = rr.Boxes3D(half_sizes=a["sizes"][sel], **common)
            elif kind == "ellipsoids":
                shape = rr.Ellipsoids3D(half_sizes=a["sizes"][sel], **common)
            else:
                shape = rr.Cylinders3D(radii=a["sizes"][sel][:, 0],
                                       lengths=2.0 * a["sizes"][sel][:, 1], **common)
            rec.log(f"{ROOM}/{kind}/{part}", shape, static=True)
            n += int(sel.sum())
    return n
