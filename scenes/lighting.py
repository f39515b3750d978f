"""Lighting as data: a ``Lighting`` value (every lamp, the ambient light and the
headlight), named presets, ramps between two lightings, and a scalar ``light_level`` for
plots.

MuJoCo's headlight lights every scene from the camera; it is part of every ``Lighting``
(its diffuse colour ``headlight``) and its ambient term is the room's ``ambient`` light,
so ``dark`` really is dark. Lamps are matched by name (``LampDesc.name``); lamps of the
room that a Lighting does not list are off. Setting a Lighting on a compiled model is
``pfmf.sim.lighting.apply``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from pfmf.scenes.description import LampDesc

from pfmf.errors import InputError, UnknownNameError

#: Rec. 601 luma weights of (R, G, B)
_LUMA = np.array([0.299, 0.587, 0.114])

PRESET_NAMES: tuple[str, ...] = ("normal", "different_colour", "dark")


def _rgb(v, what: str) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise InputError(f"{what} must be 3 finite non-negative numbers, got {v!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class LampSetting:
    """One lamp's state."""

    name: str
    """Lamp name (a ``LampDesc.name`` of the world)."""
    intensity: float
    """Multiplier of ``rgb`` (0 = off), dimensionless."""
    rgb: tuple[float, float, float]
    """Diffuse colour at intensity 1, linear RGB in [0, 1]."""


@dataclass(frozen=True)
class Lighting:
    """The lighting of a room: every lamp, the ambient light and the headlight."""

    lamps: tuple[LampSetting, ...]
    """Each lamp's setting."""
    ambient: tuple[float, float, float] = (0.12, 0.12, 0.12)
    """Ambient RGB reaching every surface (MuJoCo headlight ambient), [0, 1]."""
    headlight: tuple[float, float, float] = (0.12, 0.12, 0.12)
    """Diffuse RGB of the light from the camera (MuJoCo headlight diffuse), [0, 1]."""
    name: str = "custom"
    """Preset name, or ``custom``."""

    def scaled(self, factor: float, *, name: str | None = None) -> Lighting:
        """Every source multiplied by ``factor`` (>= 0)."""
        if not np.isfinite(factor) or factor < 0:
            raise InputError(f"lighting scale factor must be >= 0, got {factor!r}")
        return Lighting(
            lamps=tuple(replace(lp, intensity=lp.intensity * factor) for lp in self.lamps),
            ambient=tuple(float(c * factor) for c in self.ambient),
            headlight=tuple(float(c * factor) for c in self.headlight),
            name=name or self.name,
        )

    def to_dict(self) -> dict:
        """Plain JSON-able data (``from_dict`` inverts it)."""
        return {
            "name": self.name,
            "ambient": list(self.ambient),
            "headlight": list(self.headlight),
            "lamps": [{"name": lp.name, "intensity": lp.intensity, "rgb": list(lp.rgb)}
                      for lp in self.lamps],
        }

    @staticmethod
    def from_dict(d: dict) -> Lighting:
        """The Lighting of ``to_dict`` data."""
        try:
            return Lighting(
                lamps=tuple(LampSetting(str(lp["name"]), float(lp["intensity"]),
                                        _rgb(lp["rgb"], "lamp rgb")) for lp in d["lamps"]),
                ambient=_rgb(d["ambient"], "ambient"),
                headlight=_rgb(d["headlight"], "headlight"),
                name=str(d.get("name", "custom")),
            )
        except (KeyError, TypeError) as exc:
            raise InputError(f"lighting data lacks field {exc}") from None


def preset(name: str, lamps: Sequence[LampDesc], *,
           cast_rgb: tuple[float, float, float] = (1.0, 0.45, 0.08),
           dark_fraction: float = 0.03) -> Lighting:
    """Named lighting of a room with ``lamps``.

    ``normal``: every lamp at its own diffuse colour, white ambient and headlight.
    ``different_colour``: the same energy in the colour ``cast_rgb`` (default sodium orange).
    ``dark``: ``normal`` scaled by ``dark_fraction`` (a few percent).
    """
    if name not in PRESET_NAMES:
        raise UnknownNameError("lighting preset", name, PRESET_NAMES)
    normal = Lighting(
        lamps=tuple(LampSetting(lp.name, 1.0, _rgb(lp.diffuse, f"lamp {lp.name} diffuse"))
                    for lp in lamps),
        name="normal",
    )
    if name == "normal":
        return normal
    if name == "dark":
        if not 0.0 <= dark_fraction < 1.0:
            raise InputError(f"dark_fraction must be in [0, 1), got {dark_fraction!r}")
        return normal.scaled(dark_fraction, name="dark")
    cast = np.asarray(_rgb(cast_rgb, "cast_rgb"))
    if cast.max() <= 0:
        raise InputError("cast_rgb must not be black")
    cast = cast / cast.max()

    def tint(rgb) -> tuple[float, float, float]:
        level = float(np.max(rgb)) * 1.3  # same peak brightness, all in the cast colour
        return tuple(float(c) for c in np.clip(cast * level, 0.0, 1.0))

    return Lighting(
        lamps=tuple(replace(lp, rgb=tint(lp.rgb)) for lp in normal.lamps),
        ambient=tint(normal.ambient),
        headlight=tint(normal.headlight),
        name="different_colour",
    )


def _interp(a, b, t: float) -> tuple[float, ...]:
    return tuple(float(x) for x in (1.0 - t) * np.asarray(a) + t * np.asarray(b))


def ramp(a: Lighting, b: Lighting, n: int) -> list[Lighting]:
    """``n`` lightings from ``a`` to ``b`` inclusive, linear in every lamp colour (a lamp
    missing from one end is off there)."""
    if int(n) != n or n < 1:
        raise InputError(f"ramp length must be a positive integer, got {n!r}")
    n = int(n)
    if n == 1:
        return [a]
    la = {lp.name: np.asarray(lp.rgb) * lp.intensity for lp in a.lamps}
    lb = {lp.name: np.asarray(lp.rgb) * lp.intensity for lp in b.lamps}
    order = [lp.name for lp in a.lamps] + [lp.name for lp in b.lamps if lp.name not in la]
    zero = np.zeros(3)
    out = []
    for k in range(n):
        t = k / (n - 1)
        lamps = []
        for name in order:
            c = (1.0 - t) * la.get(name, zero) + t * lb.get(name, zero)
            peak = float(c.max())
            rgb = tuple(float(v) for v in (c / peak if peak > 0 else c))
            lamps.append(LampSetting(name, peak, rgb))
        out.append(Lighting(lamps=tuple(lamps), ambient=_interp(a.ambient, b.ambient, t),
                            headlight=_interp(a.headlight, b.headlight, t),
                            name=f"ramp {a.name}->{b.name} {k}/{n - 1}"))
    return out


def _luma_total(lighting: Lighting) -> float:
    total = sum(lp.intensity * float(_LUMA @ np.asarray(lp.rgb)) for lp in lighting.lamps)
    return total + float(_LUMA @ np.asarray(lighting.ambient)) \
        + float(_LUMA @ np.asarray(lighting.headlight))


def light_level(lighting: Lighting, *, reference: Lighting) -> float:
    """Total luma of every source relative to ``reference`` (1 = as bright, 0 = black)."""
    ref = _luma_total(reference)
    if ref <= 0:
        raise InputError("reference lighting is black; light_level needs a lit reference")
    return _luma_total(lighting) / ref
