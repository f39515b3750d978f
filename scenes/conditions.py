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
from pfmf.scenes.lighting import preset, ramp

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


TRAINING_LIGHTS: tuple[str, ...] = ("random", "normal")
"""How a verifier's training views are lit: ``random`` (randomised light, below) or
``normal`` only (as the paper's learning phase is)."""


def training_lightings(lamps: Sequence[LampDesc], rng: np.random.Generator, count: int, *,
                       mode: str = "random") -> list:
    """``count`` lightings for the training views of one scene whose room has ``lamps``.

    ``normal``: the normal preset every time. ``random``: the first is normal at a random
    level (0.6-1.2 of normal); the others are, in turn, a colour cast of random hue and
    saturation at a random strength (blended with normal by 0.35-1), and the dark at a random
    level (1.5-15 % of normal). The hues are drawn over the whole circle, not from the test
    casts (``CAST_COLOURS``), so a verifier trained on them has not seen the test lights.
    """
    if mode not in TRAINING_LIGHTS:
        raise UnknownNameError("training light", mode, TRAINING_LIGHTS)
    normal = preset("normal", lamps)
    if mode == "normal":
        return [normal] * count
    out = []
    for k in range(count):
        kind = ("level", "cast", "dark")[0 if k == 0 else 1 + (k - 1) % 2]
        if kind == "level":
            out.append(normal.scaled(float(rng.uniform(0.6, 1.2)), name="normal"))
        elif kind == "dark":
            out.append(preset("dark", lamps, dark_fraction=float(rng.uniform(0.015, 0.15))))
        else:
            hue, sat = float(rng.uniform(0.0, 1.0)), float(rng.uniform(0.55, 1.0))
            rgb = _hsv_rgb(hue, sat)
            full = preset("different_colour", lamps, cast_rgb=rgb)
            t = float(rng.uniform(0.35, 1.0))
            out.append(_blend(normal, full, t))
    return out


def _hsv_rgb(h: float, s: float) -> tuple[float, float, float]:
    """Colour of hue ``h`` (0-1) and saturation ``s`` at value 1, linear RGB."""
    i, f = int(h * 6.0) % 6, h * 6.0 - int(h * 6.0)
    p, q, t = 1.0 - s, 1.0 - s * f, 1.0 - s * (1.0 - f)
    return [(1, t, p), (q, 1, p), (p, 1, t), (p, q, 1), (t, p, 1), (1, p, q)][i]


def _blend(a, b, t: float):
    """The lighting a fraction ``t`` (to 0.01) of the way from ``a`` to ``b``."""
    return ramp(a, b, 101)[int(round(t * 100))]


def training_light_names(count: int) -> tuple[str, ...]:
    """The names the ``count`` training lightings of a scene are written under."""
    return tuple(f"light_{k}" for k in range(count))
