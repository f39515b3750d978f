"""``pfmf render``: one rig frame of a built-in room to files (shared/DESIGN.md, "Files on
disk"): ``scene.xml`` (+ ``textures/``), the colour, depth, TOF and segmentation PNGs,
``frame.json`` and ``points.npz``.

``--room living`` (default) uses ``scenes.room.living_room()`` and the 20 viewpoints of
``scenes.viewpoints``; ``--room calibration`` the calibration room and its built-in views
(also the fallback while the living room modules cannot be imported). The lighting of a
condition comes from ``scenes.conditions`` (drawn from ``--seed``), else from
``sim.lighting.preset``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from detector.errors import InputError, UnknownNameError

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


def _room(name: str):
    """(WorldDesc, [(view name, T_world_rig)], room actually used)."""
    if name not in ("living", "calibration"):
        raise UnknownNameError("room", name, ("living", "calibration"))
    if name == "living":
        try:
            from scenes.room import living_room
            from scenes.viewpoints import VIEWPOINTS
        except ImportError:
            name = "calibration"
        else:
            return living_room(), [(v.name, v.T_world_rig) for v in VIEWPOINTS], "living"
    from scenes.calibration_room import calibration_room, calibration_viewpoints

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


def _lighting(condition: str, lamps, seed: int):
    import numpy as np

    from sim import lighting

    if condition not in CONDITIONS:
        raise UnknownNameError("condition", condition, CONDITIONS)
    try:
        from scenes.conditions import scene_lightings
    except ImportError:
        return lighting.preset(condition, lamps)
    per_condition = scene_lightings(lamps, np.random.default_rng(seed))
    return lighting.Lighting.from_dict(per_condition[condition])


def run(args: argparse.Namespace) -> int:
    import numpy as np

    import sim  # noqa: F401  (offscreen backend before MuJoCo)
    from sim import lighting
    from sim.io import write_frame
    from sim.rig import RigConfig, SensorRig
    from sim.world import build_world, quality_preset

    quality_preset(args.quality)  # unknown preset -> error listing the valid ones
    if args.condition not in CONDITIONS:
        raise UnknownNameError("condition", args.condition, CONDITIONS)
    desc, views, room = _room(args.room)
    view_name, T = _view(str(args.view), views)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    light = _lighting(args.condition, desc.lamps, args.seed)
    rig_cfg = RigConfig(noise=not args.no_noise)
    world = build_world(desc, rig=rig_cfg, T_world_rig=T, quality=args.quality)
    lighting.apply(world.model, light)
    with SensorRig(world) as rig:
        frame = rig.capture(np.random.default_rng(args.seed))
    write_frame(out, frame, world)
    valid = np.isfinite(frame.depth)
    print(f"{room} room, view {args.view} ({view_name}), {args.condition}, {args.quality}: "
          f"wrote {out}/ (mean grey {frame.colour.mean():.1f}, registered depth on "
          f"{100 * valid.mean():.0f}% of pixels, light level {frame.light_level:.3f})")
    return 0
