"""Lighting of a compiled MuJoCo model: set a ``pfmf.scenes.lighting.Lighting`` on it, read
back the one in force, and scale every source for a render.

Lamps are matched by name (``LampDesc.name``); lamps of the model that a Lighting does not
list are switched off. The headlight is always on; its ambient and diffuse colours are the
Lighting's ``ambient`` and ``headlight``.
"""

from __future__ import annotations

import mujoco
import numpy as np
from pfmf.scenes.lighting import LampSetting, Lighting

from pfmf.errors import UnknownNameError


def apply(model: mujoco.MjModel, lighting: Lighting) -> None:
    """Set ``lighting`` on a compiled model in place (no recompile)."""
    names = {model.light(i).name: i for i in range(model.nlight)}
    given = {lp.name for lp in lighting.lamps}
    unknown = given - names.keys()
    if unknown:
        raise UnknownNameError("lamp", sorted(unknown)[0], names)
    model.light_active[:] = 0
    model.light_diffuse[:] = 0.0
    model.light_specular[:] = 0.0
    model.light_ambient[:] = 0.0
    for lp in lighting.lamps:
        i = names[lp.name]
        rgb = np.asarray(lp.rgb) * float(lp.intensity)
        model.light_diffuse[i] = rgb
        model.light_specular[i] = 0.15 * rgb
        model.light_active[i] = 1 if lp.intensity > 0 else 0
    model.vis.headlight.ambient[:] = lighting.ambient
    model.vis.headlight.diffuse[:] = lighting.headlight
    model.vis.headlight.specular[:] = 0.0
    model.vis.headlight.active = 1


def current(model: mujoco.MjModel, *, name: str = "custom") -> Lighting:
    """The Lighting a compiled model is set to now (inverse of ``apply``)."""
    lamps = []
    for i in range(model.nlight):
        c = np.asarray(model.light_diffuse[i], dtype=np.float64) * float(model.light_active[i])
        peak = float(c.max())
        rgb = tuple(float(v) for v in (c / peak if peak > 0 else np.ones(3)))
        lamps.append(LampSetting(model.light(i).name, peak, rgb))
    hl = model.vis.headlight
    on = float(hl.active)
    return Lighting(lamps=tuple(lamps),
                    ambient=tuple(float(v) * on for v in hl.ambient),
                    headlight=tuple(float(v) * on for v in hl.diffuse), name=name)


def peak_level(model: mujoco.MjModel) -> float:
    """Largest colour channel of any light source of the model now (lamps and headlight)."""
    act = model.light_active.astype(bool)
    lamp = float((model.light_diffuse[act] + model.light_ambient[act]).max()) if act.any() else 0.0
    hl = model.vis.headlight
    head = float(max(np.max(hl.ambient), np.max(hl.diffuse))) if hl.active else 0.0
    return max(lamp, head)


def scale_model_lights(model: mujoco.MjModel, factor: float) -> None:
    """Multiply every source of the model by ``factor`` in place (the renderer is linear in
    them, so a render of a dim room can be made at full precision and scaled back)."""
    model.light_diffuse[:] *= factor
    model.light_ambient[:] *= factor
    model.light_specular[:] *= factor
    hl = model.vis.headlight
    hl.ambient[:] = hl.ambient * factor
    hl.diffuse[:] = hl.diffuse * factor
    hl.specular[:] = hl.specular * factor
