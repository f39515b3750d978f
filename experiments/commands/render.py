"""``pfmf render``: one rig frame of a built-in room to files (shared/DESIGN.md, "Files on
disk"): ``scene.xml`` (+ ``textures/``), the colour, depth, TOF and segmentation PNGs,
``frame.json`` and ``points.npz``.

``--room living`` (default) uses ``scenes.room.living_room()`` and the 20 viewpoints of
``scenes.viewpoints``; ``--room calibration`` the calibration room and its built-in views
(also the fallback while the living room modules cannot be imported). The lighting of a
condition comes from ``scenes.conditions`` (drawn from ``--seed``), else from
``scenes.lighting.preset``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from pfmf.scenes import lighting
from pfmf.scenes.calibration_room import calibration_room, calibration_viewpoints
from pfmf.scenes.catalogue import OBJECT_NAMES, get_object
from pfmf.sim.io import write_frame
from pfmf.sim.lighting import apply as apply_lighting
from pfmf.sim.rig import RigConfig, SensorRig
from pfmf.sim.world import build_world, quality_preset
from PIL import Image

from pfmf.errors import InputError, UnknownNameError

HELP = "render one rig frame (colour, registered depth, TOF, segmentation) to files"

CONDITIONS = ("normal", "different_colour", "dark")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--view", required=True,
                   help="viewpoint index (0-19 in the living room) or name")
    p.add_argument("--condition", required=True,
                   help="lighting condition: normal, different_colour or dark")
    p.add_argument("--out", required=True, help="output directory of the frame")
    p.add_argument("--quality", default="fast", help="render preset: fast (default) or quality")
    p.add_argument("--room", default="living",
                   help="living (default) or calibration")
    p.add_argument("--no-noise", action="store_true",
                   help="ideal sensors (no TOF or CCD noise)")
    p.add_argument("--objects", default=None,
                   help="comma-separated catalogue objects to stand upright, in a row, on "
                        "the support surface the view looks at (living room)")
    p.add_argument("--sheet", metavar="PNG", default=None,
                   help="also render all three conditions and write a contact sheet PNG "
                        "(colour per condition, dark x8, registered depth, TOF depth and "
                        "amplitude, segmentation, right CCD)")


def _room(name: str):
    """(WorldDesc, [(view name, T_world_rig)], room actually used)."""
    if name not in ("living", "calibration"):
        raise UnknownNameError("room", name, ("living", "calibration"))
    if name == "living":
        try:  # here, so that the command still renders while these modules cannot be imported
            from pfmf.scenes.room import living_room
            from pfmf.scenes.viewpoints import VIEWPOINTS
        except ImportError:
            name = "calibration"
        else:
            return living_room(), [(v.name, v.T_world_rig) for v in VIEWPOINTS], "living"
    return calibration_room(), calibration_viewpoints(), name


def _view(text: str, views: list) -> tuple[str, object]:
    names = [n for n, _ in views]
    valid = [f"{i} ({n})" for i, n in enumerate(names)]
    if text.lstrip("-").isdigit():
        i = int(text)
        if not 0 <= i < len(views):
            raise UnknownNameError("view", text, valid)
        return views[i]
    if text in names:
        return views[names.index(text)]
    raise UnknownNameError("view", text, valid)


def _with_objects(desc, names: str, T_world_rig):
    """``desc`` with the named catalogue objects in a row on the support surface nearest
    to the point the view looks at (upright, resting on it, no physics)."""
    from pfmf.scenes.room import supports_of  # here: the living room's module (see _room)

    objs = [n.strip() for n in names.split(",") if n.strip()]
    for n in objs:
        if n not in OBJECT_NAMES:
            raise UnknownNameError("object", n, OBJECT_NAMES)
    sups = supports_of(desc)
    if not sups:
        raise InputError("--objects needs a room with support surfaces (the living room)")
    eye, ray = T_world_rig[:3, 3], T_world_rig[:3, 2]

    def miss(sp) -> float:  # distance of the support's centre from the viewing ray
        c = np.array([(sp.rect[0] + sp.rect[2]) / 2, (sp.rect[1] + sp.rect[3]) / 2, sp.z])
        return float(np.linalg.norm(np.cross(c - eye, ray)))

    sp = min(sups, key=miss)
    x0, y0, x1, y1 = sp.rect
    long_x = (x1 - x0) >= (y1 - y0)
    frags = []
    for k, n in enumerate(objs):
        o = get_object(n)
        t = (k + 1) / (len(objs) + 1)
        xy = (x0 + t * (x1 - x0), (y0 + y1) / 2) if long_x else ((x0 + x1) / 2,
                                                                  y0 + t * (y1 - y0))
        frags.append(o.world_fragment(k + 1, (*xy, sp.z + float(o.size_m[2]) / 2 + 0.002)))
    return desc.merged(*frags)


def contact_sheet(frames: dict, path, *, tile: tuple[int, int] = (256, 192)) -> None:
    """Write a 3 x 3 sheet of the frames of each condition (``frames``: condition ->
    Frame) as a palette PNG (small enough for the docs)."""
    def depth_img(d, lo=0.5, hi=4.5):
        x = np.clip((np.nan_to_num(d, nan=0.0) - lo) / (hi - lo), 0, 1)
        img = cv2.applyColorMap((x * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
        img[~np.isfinite(d)] = 0
        return img

    def label(img, text):
        img = cv2.resize(img, tile, interpolation=cv2.INTER_AREA
                         if img.shape[1] > tile[0] else cv2.INTER_NEAREST)
        cv2.putText(img, text, (5, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3,
                    cv2.LINE_AA)
        cv2.putText(img, text, (5, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1,
                    cv2.LINE_AA)
        return img

    n, dk = frames["normal"], frames["dark"]
    seg = n.segmentation
    seg_img = cv2.applyColorMap(((seg * 67) % 256).astype(np.uint8), cv2.COLORMAP_HSV)
    seg_img[seg == 0] = (60, 60, 60)
    amp = n.tof_amplitude if n.tof_amplitude is not None else np.zeros_like(n.tof_depth)
    amp_img = cv2.applyColorMap((np.clip(amp / 0.15, 0, 1) * 255).astype(np.uint8),
                                cv2.COLORMAP_VIRIDIS)
    tiles = [
        label(n.colour, "normal"),
        label(frames["different_colour"].colour, "different_colour"),
        label(dk.colour, f"dark (mean grey {dk.colour.mean():.1f})"),
        label(np.clip(dk.colour.astype(np.int32) * 8, 0, 255).astype(np.uint8), "dark x8"),
        label(depth_img(n.depth), "registered depth 0.5-4.5 m"),
        label(depth_img(n.tof_depth), "TOF depth 176 x 144"),
        label(amp_img, "TOF amplitude"),
        label(seg_img, "segmentation (instances)"),
        label(n.colour_right, "right CCD"),
    ]
    sheet = np.vstack([np.hstack(tiles[i:i + 3]) for i in (0, 3, 6)])
    img = Image.fromarray(cv2.cvtColor(sheet, cv2.COLOR_BGR2RGB)).quantize(
        colors=192, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    img.save(path, optimize=True)


def _lighting(condition: str, lamps, seed: int):
    if condition not in CONDITIONS:
        raise UnknownNameError("condition", condition, CONDITIONS)
    try:  # here: without the scene conditions, the preset of the condition (module doc)
        from pfmf.scenes.conditions import scene_lightings
    except ImportError:
        return lighting.preset(condition, lamps)
    per_condition = scene_lightings(lamps, np.random.default_rng(seed))
    return lighting.Lighting.from_dict(per_condition[condition])


def run(args: argparse.Namespace) -> int:
    quality_preset(args.quality)  # unknown preset -> error listing the valid ones
    if args.condition not in CONDITIONS:
        raise UnknownNameError("condition", args.condition, CONDITIONS)
    desc, views, room = _room(args.room)
    view_name, T = _view(str(args.view), views)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    if args.objects:
        desc = _with_objects(desc, args.objects, np.asarray(T))
    rig_cfg = RigConfig(noise=not args.no_noise)
    world = build_world(desc, rig=rig_cfg, T_world_rig=T, quality=args.quality)
    frames = {}
    with SensorRig(world) as rig:
        for c in (CONDITIONS if args.sheet else (args.condition,)):
            frames[c] = rig.capture(np.random.default_rng(args.seed),
                                    lighting=_lighting(c, desc.lamps, args.seed))
        apply_lighting(world.model, _lighting(args.condition, desc.lamps, args.seed))
    frame = frames[args.condition]
    write_frame(out, frame, world)
    if args.sheet:
        contact_sheet(frames, args.sheet)
    valid = np.isfinite(frame.depth)
    print(f"{room} room, view {args.view} ({view_name}), {args.condition}, {args.quality}: "
          f"wrote {out}/ (mean grey {frame.colour.mean():.1f}, registered depth on "
          f"{100 * valid.mean():.0f}% of pixels, light level {frame.light_level:.3f})")
    return 0
