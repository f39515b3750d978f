"""The three scene conditions and the lighting of each, per scene.

``normal``: every lamp at its own colour. ``different_colour``: a strong colour cast drawn
per scene (sodium orange, deep blue, green, magenta, red, violet) at the same energy.
``dark``: a few percent of ``normal``, so the colour image is dark, noisy and quantised.
What the conditions do to the images and to detection: ``docs/results/lighting.md``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pfmf.scenes.description import LampDesc
from pfmf.scenes.lighting import preset

from pfmf.errors import UnknownNameError

CONDITIONS: tuple[str, ...] = ("normal", "different_colour", "dark")
"""Condition names, in the order scenes are rendered."""

CAST_COLOURS: dict[str, tuple[float, float, float]] = {
    "sodium_orange": (1.0, 0.45, 0.06),
    "deep_blue": (0.12, 0.25, 1.0),
    "green": (0.2, 1.0, 0.15),
    "magenta": (1.0, 0.1, 0.85),
    "red": (1.0, 0.12, 0.08),
    "violet": (0.5, 0.12, 1.0),
}
"""The colour casts of ``different_colour`` (linear RGB, peak 1) a scene draws from."""

DARK_FRACTION_RANGE: tuple[float, float] = (0.03, 0.06)
"""Range of the ``dark`` light level drawn per scene, fraction of ``normal``."""


def check_condition(name: str) -> str:
    """``name`` if it is a condition, else UnknownNameError listing the valid ones."""
    if name not in CONDITIONS:
        raise UnknownNameError("condition", name, CONDITIONS)
    return name


def draw_condition_params(rng: np.random.Generator) -> dict:
    """Draw one scene's lighting parameters: ``{"cast": name, "cast_rgb": (3,),
    "dark_fraction": float}``. The cast colour is jittered a little around its preset."""
    names = tuple(CAST_COLOURS)
    cast = names[int(rng.integers(len(names)))]
    jitter = rng.uniform(-0.08, 0.08, 3)
    rgb = np.clip(np.asarray(CAST_COLOURS[cast]) + jitter, 0.02, 1.0)
    rgb = rgb / rgb.max()
    dark = float(rng.uniform(*DARK_FRACTION_RANGE))
    return {"cast": cast, "cast_rgb": tuple(round(float(c), 4) for c in rgb),
            "dark_fraction": round(dark, 4)}


def scene_lightings(lamps: Sequence[LampDesc], rng: np.random.Generator) -> dict[str, dict]:
    """Condition -> lighting as plain data (``scenes.lighting.Lighting.to_dict``) for one
    scene whose room has ``lamps``; the cast colour and dark level are drawn from ``rng``."""
    params = draw_condition_params(rng)
    out = {}
    for c in CONDITIONS:
        light = preset(c, lamps, cast_rgb=params["cast_rgb"],
                                dark_fraction=params["dark_fraction"])
        d = light.to_dict()
        if c == "different_colour":
            d["name"] = f"different_colour:{params['cast']}"
        out[c] = d
    return out
