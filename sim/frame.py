"""The Frame: one synchronised capture of the TOF + twin-CCD rig (pure numpy, no MuJoCo).

Conventions: images are row-major (H, W); camera frames use OpenCV axes (x right, y down,
z forward); ``T_a_b`` maps points in frame b to frame a (4 x 4, metres).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class CameraInfo:
    """Intrinsics and pose of one camera of the rig."""

    name: str
    """MuJoCo camera name (``ccd_left``, ``ccd_right``, ``tof``)."""
    K: np.ndarray
    """(3, 3) float64 pinhole intrinsics, pixels."""
    width: int
    """Image width, pixels."""
    height: int
    """Image height, pixels."""
    T_world_cam: np.ndarray
    """(4, 4) float64 pose of the camera in the world, OpenCV camera axes, metres."""


@dataclass(frozen=True, eq=False)
class Frame:
    """One rig capture. ``colour``/``depth``/``K`` are all the detector reads."""

    colour: np.ndarray
    """(H, W, 3) uint8 BGR image of the reference (left) CCD."""
    colour_right: np.ndarray
    """(H, W, 3) uint8 BGR image of the right CCD."""
    depth: np.ndarray
    """(H, W) float32 metres (planar z), TOF depth registered to the left CCD; NaN invalid."""
    tof_depth: np.ndarray
    """(h, w) float32 metres at TOF resolution (176 x 144); NaN invalid."""
    K: np.ndarray
    """(3, 3) float64 intrinsics of the reference (left) CCD."""
    cameras: dict[str, CameraInfo]
    """``ccd_left``, ``ccd_right``, ``tof`` -> CameraInfo."""
    segmentation: np.ndarray
    """(H, W) int32 ground-truth instance ids at the left CCD (0 = background). Scoring only."""
    points_tof: np.ndarray
    """(N, 3) float32 valid TOF points in the TOF camera frame (OpenCV axes), metres."""
    points_colour: np.ndarray
    """(N, 3) uint8 BGR colour of each TOF point, from a CCD that sees it."""
    points_source: np.ndarray
    """(N,) int8: 0 coloured by the left CCD, 1 by the right CCD, -1 seen by neither."""
    tof_amplitude: np.ndarray | None = None
    """(h, w) float32 returned NIR amplitude (arbitrary units, 1 = white at 1 m), or None."""
    instances: dict[int, str] = field(default_factory=dict)
    """Instance id -> object name, for ids in ``segmentation``."""
    lighting: dict | None = None
    """The Lighting in force, as plain data (``scenes.lighting.Lighting.to_dict``)."""
    light_level: float = 1.0
    """Scalar light level for plots (1 = normal, 0 = black)."""
    time: float = 0.0
    """Capture time, seconds (or the frame index of a sequence)."""

    @property
    def T_world_ccd(self) -> np.ndarray:
        """(4, 4) pose of the reference (left) CCD."""
        return self.cameras["ccd_left"].T_world_cam

    @property
    def T_world_tof(self) -> np.ndarray:
        """(4, 4) pose of the TOF camera."""
        return self.cameras["tof"].T_world_cam

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the reference CCD image."""
        return int(self.colour.shape[1]), int(self.colour.shape[0])
