"""The 20 base viewpoints of the living room: rig poses at a home robot's head height
(1.0-1.4 m) looking at the coffee table, the shelves, the sofa, the TV stand and the floor,
with the surfaces 0.6-3.5 m away. Poses are in OpenCV rig axes (x right, y down, z
forward) at the rig centre (the TOF)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pfmf.errors import InputError, UnknownNameError


@dataclass(frozen=True, eq=False)
class Viewpoint:
    """A named rig pose."""

    name: str
    """Viewpoint name."""
    T_world_rig: np.ndarray
    """(4, 4) float64 pose of the rig centre in the world, OpenCV axes, metres."""


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) OpenCV-axes pose of a camera at ``eye`` (3,) looking at ``target`` (3,),
    with image "up" towards world ``up``; metres."""
    eye = np.asarray(eye, np.float64)
    z = np.asarray(target, np.float64) - eye
    n = np.linalg.norm(z)
    if n == 0:
        raise InputError("look_at: eye and target coincide")
    z /= n
    x = np.cross(z, np.asarray(up, np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise InputError("look_at: viewing direction is parallel to up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


_VIEWS = (
    ("table_from_east", (0.6, 0.0, 1.2), (-0.75, 0.0, 0.45)),
    ("table_from_southeast", (0.3, -1.4, 1.3), (-0.8, 0.0, 0.45)),
    ("table_from_northeast", (0.2, 1.2, 1.1), (-0.8, -0.1, 0.45)),
    ("table_close", (-0.05, -0.3, 1.0), (-0.8, 0.1, 0.4)),
    ("sofa_from_east", (0.4, 0.3, 1.3), (-1.9, 0.0, 0.5)),
    ("sofa_from_southeast", (-0.3, -1.6, 1.25), (-1.9, 0.0, 0.45)),
    ("sofa_close", (-1.0, -1.0, 1.15), (-1.9, 0.1, 0.42)),
    ("sofa_and_side_table", (-0.3, 0.9, 1.2), (-2.0, 1.0, 0.5)),
    ("side_table_close", (-1.05, 0.95, 1.1), (-2.15, 1.5, 0.55)),
    ("shelves_from_south", (0.7, 0.3, 1.3), (0.7, 1.8, 0.9)),
    ("shelves_low", (0.8, 0.6, 1.0), (0.7, 1.8, 0.45)),
    ("shelves_from_southwest", (-0.3, 0.2, 1.4), (0.7, 1.8, 1.1)),
    ("shelves_from_southeast", (1.7, 0.3, 1.2), (0.6, 1.8, 0.7)),
    ("tv_stand_from_west", (0.2, 0.0, 1.2), (2.25, 0.0, 0.55)),
    ("tv_stand_from_southwest", (0.5, -1.4, 1.3), (2.2, 0.3, 0.5)),
    ("tv_stand_from_northwest", (0.6, 1.2, 1.1), (2.2, -0.4, 0.5)),
    ("floor_from_north", (0.8, 1.3, 1.3), (0.8, -0.5, 0.0)),
    ("floor_centre", (1.5, 1.0, 1.2), (0.5, -0.5, 0.0)),
    ("floor_and_table", (1.6, -1.5, 1.3), (-0.3, 0.2, 0.2)),
    ("room_from_northeast", (1.8, 1.3, 1.35), (-1.2, -0.3, 0.4)),
)
"""(name, eye, look-at point) of each base viewpoint, metres."""

VIEWPOINTS: tuple[Viewpoint, ...] = tuple(
    Viewpoint(name, look_at(eye, target)) for name, eye, target in _VIEWS
)
"""The 20 base viewpoints, in a fixed order."""

VIEWPOINT_NAMES: tuple[str, ...] = tuple(v.name for v in VIEWPOINTS)
"""Their names, in the same order."""


def get_viewpoint(name_or_index: str | int) -> Viewpoint:
    """A viewpoint by name or by index in ``VIEWPOINTS``; unknown ones raise
    UnknownNameError listing the valid names."""
    if isinstance(name_or_index, (int, np.integer)) and not isinstance(name_or_index, bool):
        i = int(name_or_index)
        if 0 <= i < len(VIEWPOINTS):
            return VIEWPOINTS[i]
        raise UnknownNameError("viewpoint", name_or_index, [*VIEWPOINT_NAMES, f"0..{len(VIEWPOINTS) - 1}"])
    for v in VIEWPOINTS:
        if v.name == name_or_index:
            return v
    raise UnknownNameError("viewpoint", name_or_index, VIEWPOINT_NAMES)
