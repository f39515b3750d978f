"""``pfmf objects [--json] [--sheet PNG]``: the catalogue of the 18 target objects."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
from pfmf.scenes.catalogue import OBJECT_NAMES, get_object

from pfmf.fileio import atomic_write_png

HELP = "list the 18 target objects (tags, vertex counts, sizes); --sheet renders them"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    parser.add_argument("--sheet", metavar="PNG", default=None,
                        help="also render a contact sheet of all objects to PNG")
    parser.add_argument("--tile", type=int, default=200, metavar="PX",
                        help="contact-sheet tile height in pixels (default 200)")


def table(rows: list[dict], build_ms: list[float]) -> str:
    """The catalogue as a fixed-width text table."""
    head = f"{'name':<15} {'vertices':>8} {'size cm (x y z)':>20} {'build ms':>8}  tags"
    lines = [head, "-" * len(head)]
    for r, ms in zip(rows, build_ms, strict=True):
        size = " ".join(f"{100 * s:5.1f}" for s in r["size_m"])
        lines.append(f"{r['name']:<15} {r['vertices']:>8} {size:>20} {ms:>8.0f}  "
                     f"{', '.join(r['tags'])}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    assets, build_ms = [], []
    for name in OBJECT_NAMES:
        t0 = time.perf_counter()
        assets.append(get_object(name))
        build_ms.append(1000 * (time.perf_counter() - t0))
    rows = [a.to_dict() for a in assets]
    text = (json.dumps(rows, indent=2, sort_keys=True) if args.json
            else table(rows, build_ms)) + "\n"
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. piped into head: not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    if args.sheet:
        sheet = render_contact_sheet(assets, tile_h=int(args.tile))
        atomic_write_png(args.sheet, np.ascontiguousarray(sheet[:, :, ::-1]))
        print(f"wrote {args.sheet} ({sheet.shape[1]} x {sheet.shape[0]})", file=sys.stderr)
    return 0


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(4, 4) camera pose at ``eye`` looking at ``target`` (OpenCV axes, world z up)."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = eye
    return T


def render_contact_sheet(assets: list, *, tile_h: int = 240, cols: int = 6,
                         azimuth_deg: float = -50.0, elevation_deg: float = 28.0) -> np.ndarray:
    """(H, W, 3) uint8 RGB sheet: every object standing on a grey floor, seen by the rig's
    left CCD from the front-right and above, framed to its own size (so tiles are not to
    one scale), its name and size in cm written in the tile corner.

    All objects share one compiled world (so it also shows that instances coexist)."""
    # here: MuJoCo and the renderer only for --sheet, so that the listing stays fast
    import cv2
    from pfmf.sim import gl  # chooses the offscreen OpenGL backend before MuJoCo is imported

    if hasattr(gl, "ensure_backend"):
        gl.ensure_backend()
    import mujoco
    from pfmf.scenes.description import BodyDesc, GeomDesc, LampDesc, WorldDesc
    from pfmf.sim.rig import RigConfig, T_rig_cam
    from pfmf.sim.world import build_world

    spacing = 2.5
    places = [np.array([spacing * (i % cols), spacing * (i // cols), 0.0])
              for i in range(len(assets))]
    floor = BodyDesc(name="floor", geoms=(GeomDesc(name="floor", type="plane",
                                                   size=(40.0, 40.0, 0.1),
                                                   rgba=(0.5, 0.52, 0.55, 1.0)),))
    lamps = (LampDesc(name="key", pos=(0.0, 0.0, 6.0), dir=(0.4, 0.6, -1.0), directional=True,
                      castshadow=False, diffuse=(0.75, 0.75, 0.72)),
             LampDesc(name="fill", pos=(0.0, 0.0, 6.0), dir=(-0.5, 0.3, -0.6),
                      directional=True, castshadow=False, diffuse=(0.3, 0.3, 0.33)))
    world_desc = WorldDesc(name="contact_sheet", bodies=(floor,), lamps=lamps, extent=12.0)
    fragments = [a.world_fragment(i + 1, p + (0.0, 0.0, -a.rest_height_m))
                 for i, (a, p) in enumerate(zip(assets, places, strict=True))]
    world_desc = world_desc.merged(*fragments, name="contact_sheet")
    rig = RigConfig()
    world = build_world(world_desc, rig=rig, T_world_rig=np.eye(4), quality="fast")
    world.model.vis.headlight.ambient[:] = 0.35
    world.model.vis.headlight.diffuse[:] = 0.25
    tile_w = tile_h * rig.ccd.width // rig.ccd.height
    vfov = 2 * np.arctan(np.tan(np.radians(rig.ccd.hfov_deg) / 2) * rig.ccd.height
                         / rig.ccd.width)
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    view_dir = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    T_cam_rig = np.linalg.inv(T_rig_cam(rig, "ccd_left"))
    tiles = []
    with mujoco.Renderer(world.model, height=tile_h, width=tile_w) as renderer:
        for a, p in zip(assets, places, strict=True):
            centre = p + (0.0, 0.0, -a.rest_height_m)
            radius = 0.5 * float(np.linalg.norm(a.size_m))
            dist = radius / np.tan(0.4 * vfov)
            world.set_rig_pose(look_at(centre + dist * view_dir, centre) @ T_cam_rig)
            renderer.update_scene(world.data, camera="ccd_left")
            img = renderer.render().copy()
            label = f"{a.name}  {' x '.join(f'{100 * x:.0f}' for x in a.size_m)} cm"
            cv2.putText(img, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1,
                        cv2.LINE_AA)
            tiles.append(img)
    while len(tiles) % cols:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.concatenate(tiles[i:i + cols], axis=1) for i in range(0, len(tiles), cols)]
    return np.concatenate(rows, axis=0)
