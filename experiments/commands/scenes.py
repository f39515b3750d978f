"""``pfmf scenes``: synthesise a scene set (``experiments.scene_set``) — N random placements,
each settled by physics and rendered in the three conditions — with ground truth, a COCO
export and resume; ``--sheets`` adds contact sheets of the first scenes."""

from __future__ import annotations

import argparse
from pathlib import Path

from pfmf.experiments.executor.choice import default_workers
from pfmf.experiments.scene_set import write_contact_sheet, write_scene_set

HELP = "synthesise N scenes x 3 conditions (normal, different_colour, dark) with ground truth"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--count", type=int, required=True, help="number of scenes (placements)")
    p.add_argument("--out", required=True, help="output directory of the scene set")
    p.add_argument("--quality", default="fast", help="render preset: fast (default) or quality")
    p.add_argument("--workers", type=int, default=default_workers(),
                   help="worker processes (default: the cores this process may use)")
    p.add_argument("--objects", default=None,
                   help="comma-separated catalogue objects to draw from (default: all 18)")
    p.add_argument("--viewpoints", default=None,
                   help="comma-separated base viewpoints to draw from (default: all 20)")
    p.add_argument("--conditions", default=None,
                   help="comma-separated conditions to render (default: all three)")
    p.add_argument("--sheets", metavar="DIR", default=None,
                   help="also write contact sheets DIR/scenes_<condition>.png of the first "
                        "12 scenes with their ground-truth boxes")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _split(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(n.strip() for n in text.split(",") if n.strip())


def run(args: argparse.Namespace) -> int:
    result = write_scene_set(args.out, count=args.count, seed=args.seed, quality=args.quality,
                             objects=_split(args.objects), viewpoints=_split(args.viewpoints),
                             conditions=_split(args.conditions), workers=args.workers,
                             progress=not args.no_progress)
    if args.sheets:
        for c in result.conditions:
            write_contact_sheet(result.out, c, Path(args.sheets) / f"scenes_{c}.png",
                                indices=range(min(12, args.count)))
    print(f"pfmf scenes: {result.summary()}")
    return 0
