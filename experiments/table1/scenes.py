"""The scene set as Table 1 reads it: its complete scene directories, in table order, and
each scene's ground truth.

A scene set (``experiments.scene_set``) is ``DIR/<condition>/<NNN>/`` with ``gt.json`` and
the ``.complete`` marker written last; ``list_scenes`` gives the complete directories as
``SceneRef``s, ``load_ground_truth`` the true boxes of one.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pfmf.scenes.synthesis import COMPLETE_MARKER

from pfmf.errors import FileFormatError
from pfmf.fileio import read_json

#: the scene-set conditions, in table order (others found on disk follow, sorted)
CONDITION_ORDER = ("normal", "different_colour", "dark")


@dataclass(frozen=True)
class SceneRef:
    """One scene directory of a scene set."""

    condition: str
    """Condition name (``normal``, ``different_colour``, ``dark``)."""
    scene: str
    """Scene id, the directory name (``000``)."""
    path: str
    """Scene directory (absolute path)."""


def list_scenes(scenes_dir: str | os.PathLike) -> list[SceneRef]:
    """Complete scene directories ``DIR/<condition>/<NNN>/`` (``gt.json`` and the set's
    ``.complete`` marker, written last), in table order; incomplete ones are left out."""
    root = Path(scenes_dir)
    if not root.is_dir():
        raise FileFormatError(root, "scene set directory not found (make one with pfmf scenes)")
    conds = [p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")]
    order = [c for c in CONDITION_ORDER if c in conds] + sorted(
        c for c in conds if c not in CONDITION_ORDER)
    refs = [
        SceneRef(c, d.name, str(d.resolve()))
        for c in order
        for d in sorted((root / c).iterdir())
        if d.is_dir() and (d / "gt.json").is_file() and (d / COMPLETE_MARKER).is_file()
    ]
    if not refs:
        raise FileFormatError(root, "no complete scene directories <condition>/<NNN>/ (with "
                              f"gt.json and {COMPLETE_MARKER}) found; valid conditions: "
                              f"{', '.join(CONDITION_ORDER)}")
    return refs


def load_ground_truth(scene: SceneRef) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Object name -> (boxes (M, 4), difficult (M,) bool) from the scene's gt.json."""
    path = Path(scene.path) / "gt.json"
    gt = read_json(path, required=("objects",))
    out: dict[str, tuple[list, list]] = {}
    for i, o in enumerate(gt["objects"]):
        try:
            box = [float(v) for v in o["box"]]
            name, diff = str(o["name"]), bool(o.get("difficult", False))
        except (KeyError, TypeError, ValueError):
            raise FileFormatError(path, "needs name and box [x, y, w, h]",
                                  field=f"objects[{i}]") from None
        if len(box) != 4:
            raise FileFormatError(path, "box must be [x, y, w, h]", field=f"objects[{i}].box")
        out.setdefault(name, ([], []))
        out[name][0].append(box)
        out[name][1].append(diff)
    return {k: (np.asarray(b, float).reshape(-1, 4), np.asarray(d, bool)) for k, (b, d)
            in out.items()}
