"""Scene synthesis: from (seed, index) to a SceneSpec, and the layout of a scene set on disk.

``synthesise_spec`` draws a placement (``scenes.placement``), hands it to a *settler* (the
physics of ``sim.drops.DropSettler``: ``scenes`` never simulates or renders itself),
and redraws until the settled scene is at rest, interpenetration-free and every target is
in view of the base viewpoint. Everything is drawn from streams seeded by (seed, index),
so a scene does not depend on the others, on their order or on the number of workers.

Set layout: ``DIR/index.json``, ``DIR/annotations.json`` and ``DIR/<condition>/<NNN>/``; a
scene directory is complete once its ``.complete`` marker (written last) exists.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pfmf.scenes.conditions import CONDITIONS, scene_lightings
from pfmf.scenes.description import LampDesc
from pfmf.scenes.placement import CameraView, Placement, draw_placement, in_view
from pfmf.scenes.room import Support
from pfmf.scenes.spec import ClutterPose, SceneSpec, TargetPose

from pfmf.errors import InputError

COMPLETE_MARKER = ".complete"
"""File written last into a finished scene directory."""

POSE_DECIMALS = 6
"""Settled poses are stored rounded to this many decimals (micrometres)."""


@dataclass(frozen=True)
class SettleOutcome:
    """What a settler reports for one placement."""

    ok: bool
    """Settled, at rest, no interpenetration."""
    reason: str
    """Why not (empty when ok)."""
    poses: dict
    """Body name (``Drop.body``) -> (pos (3,), quat (4,)), targets and clutter."""
    visible: dict
    """Body name -> fraction of sight lines from the reference CCD that reach it."""
    culprit: str = ""
    """The body that made it fail, when known."""


def scene_streams(seed: int, index: int) -> tuple[np.random.Generator, ...]:
    """Independent generators (placement, lighting, sensor noise) of scene ``index`` of
    the set with ``seed``."""
    if seed < 0 or index < 0:
        raise InputError(f"seed and index must be >= 0, got seed={seed}, index={index}")
    children = np.random.SeedSequence([int(seed), int(index)]).spawn(3)
    return tuple(np.random.default_rng(c) for c in children)


def synthesise_spec(
    seed: int,
    index: int,
    *,
    settle: Callable[[Placement], SettleOutcome],
    viewpoints: Sequence[tuple[str, CameraView]],
    supports: Sequence[Support],
    sizes: dict[str, np.ndarray],
    lamps: Sequence[LampDesc],
    max_attempts: int = 40,
    viewpoint_attempts: int = 12,
    n_range: tuple[int, int] | None = None,
) -> tuple[SceneSpec, int]:
    """The spec of scene ``index`` of set ``seed`` and the number of placements drawn.

    A placement is kept when ``settle`` accepts it and every target's centre is in view
    (0.3-4 m, inside the image) with at least one clear sight line from the reference CCD.
    A clutter item that will not settle is taken out and the rest settled again; any
    other failure draws a new placement. The base viewpoint is drawn once per scene (so
    every viewpoint is as likely), and again only after ``viewpoint_attempts`` failures.
    ``n_range`` (low, high) overrides ``draw_placement``'s number of targets drawn (None:
    its default).
    """
    rng_place, rng_light, _ = scene_streams(seed, index)
    cams = dict(viewpoints)
    last = ""
    vi = int(rng_place.integers(len(viewpoints)))
    for attempt in range(1, max_attempts + 1):
        if attempt % viewpoint_attempts == 0:
            vi = int(rng_place.integers(len(viewpoints)))
        placement = draw_placement(rng_place, viewpoints=[viewpoints[vi]], supports=supports,
                                   sizes=sizes,
                                   **({} if n_range is None else {"n_range": tuple(n_range)}))
        if not placement.targets:
            last = "no target fits in view"
            continue
        out = settle(placement)
        for _ in range(3):
            gone = [d for d in placement.clutter if d.body == out.culprit]
            if out.ok or not gone:
                break
            placement = replace(placement, drops=tuple(d for d in placement.drops
                                                       if d is not gone[0]))
            out = settle(placement)
        if not out.ok:
            last = out.reason
            continue
        cam = cams[placement.viewpoint]
        names = [d.body for d in placement.targets]
        centres = np.array([out.poses[n][0] for n in names])
        seen = in_view(centres, cam, depth_range=(0.3, 4.0), margin_px=0.0)
        if not seen.all() or min(out.visible[n] for n in names) <= 0.0:
            last = "a target left the view or is hidden"
            continue
        targets = tuple(
            TargetPose(d.name, d.instance,
                       tuple(round(float(v), POSE_DECIMALS) for v in out.poses[n][0]),
                       _round_quat(out.poses[n][1]))
            for d, n in zip(placement.targets, names, strict=True))
        clutter = tuple(
            ClutterPose(d.name, tuple(round(float(v), POSE_DECIMALS) for v in out.poses[d.body][0]),
                        _round_quat(out.poses[d.body][1]))
            for d in placement.clutter)
        spec = SceneSpec(seed=int(seed), index=int(index), viewpoint=placement.viewpoint,
                         targets=targets, clutter=clutter,
                         lighting=scene_lightings(lamps, rng_light))
        return spec, attempt
    raise InputError(f"scene {index} of seed {seed}: no acceptable placement in "
                     f"{max_attempts} attempts (last: {last})")


def _round_quat(q) -> tuple[float, float, float, float]:
    q = np.asarray(q, np.float64)
    q = q / np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    return tuple(round(float(v), POSE_DECIMALS) for v in q)


# ----------------------------------------------------------------------------- set layout
def scene_dir(root: str | os.PathLike, condition: str, index: int) -> Path:
    """``root/<condition>/<NNN>`` (three digits, more when the set is larger)."""
    return Path(root) / condition / f"{index:03d}"


def is_complete(directory: str | os.PathLike) -> bool:
    """A scene directory is complete when its marker exists."""
    return (Path(directory) / COMPLETE_MARKER).is_file()


def scene_done(root: str | os.PathLike, index: int) -> bool:
    """Scene ``index`` is done when its directory is complete in every condition."""
    return all(is_complete(scene_dir(root, c, index)) for c in CONDITIONS)


def pending_indices(root: str | os.PathLike, count: int) -> list[int]:
    """Indices in ``range(count)`` still to (re)do."""
    if count < 0:
        raise InputError(f"scene count must be >= 0, got {count}")
    return [i for i in range(count) if not scene_done(root, i)]
