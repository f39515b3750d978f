"""The TOF + twin-CCD sensor rig: its frozen configuration and camera geometry.

Rig frame (``T_world_rig``): the TOF's optical centre in OpenCV axes (x right, y down,
z forward). ``ccd_left`` sits at x = -baseline/2, ``ccd_right`` at x = +baseline/2, both
looking along the rig's z axis (a calibrated, rectified rig).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from detector.errors import UnknownNameError

#: the rig's MuJoCo camera names, in render order
CAMERA_NAMES: tuple[str, ...] = ("ccd_left", "ccd_right", "tof")


@dataclass(frozen=True)
class TofConfig:
    """Time-of-flight camera (after the MESA SwissRanger SR4000)."""

    width: int = 176
    """Image width, pixels."""
    height: int = 144
    """Image height, pixels."""
    hfov_deg: float = 43.6
    """Horizontal field of view, degrees."""
    vfov_deg: float = 34.6
    """Vertical field of view, degrees."""
    min_range_m: float = 0.3
    """Nearest valid distance, metres."""
    max_range_m: float = 5.0
    """Farthest valid distance (ambiguity range), metres."""
    sigma_ref_m: float = 0.004
    """Depth noise standard deviation at the reference amplitude, metres."""
    amplitude_ref: float = 0.6 / 1.5**2
    """Reference amplitude (albedo 0.6 facing the camera at 1.5 m), arbitrary units."""
    min_amplitude: float = 0.004
    """Returns weaker than this are invalid (NaN), arbitrary units (1 = white at 1 m)."""
    sigma_max_m: float = 0.08
    """Cap on the per-pixel depth noise standard deviation, metres."""
    flying_jump_m: float = 0.08
    """Depth step between neighbours above which a pixel mixes the two surfaces, metres."""
    flying_fraction: float = 0.5
    """Probability that a pixel at a depth step becomes a flying pixel."""


@dataclass(frozen=True)
class CcdConfig:
    """One CCD colour camera (both CCDs share it)."""

    width: int = 640
    """Image width, pixels."""
    height: int = 480
    """Image height, pixels."""
    hfov_deg: float = 60.0
    """Horizontal field of view, degrees (square pixels, centred principal point)."""
    full_well_e: float = 6000.0
    """Electrons at the brightest linear level (saturation) at gain 1, electrons."""
    exposure: float = 1.0
    """Relative exposure time (1 = nominal, set for the ``normal`` room)."""
    gain: float = 1.0
    """Analogue gain (amplifies signal, shot and read noise alike), dimensionless."""
    read_noise_e: float = 12.0
    """Read noise standard deviation, electrons."""
    black_level_dn: float = 1.0
    """Offset added before quantisation, 8-bit digital numbers."""
    gamma: float = 2.2
    """Display gamma of the encoded 8-bit image (the renderer's output is taken as sRGB-ish)."""


@dataclass(frozen=True)
class RigConfig:
    """The whole rig: one TOF between two CCDs, calibrated together."""

    tof: TofConfig = field(default_factory=TofConfig)
    """The time-of-flight camera."""
    ccd: CcdConfig = field(default_factory=CcdConfig)
    """The two colour cameras."""
    baseline_m: float = 0.1
    """Distance between the two CCD optical centres, metres (TOF in the middle)."""
    ccd_offset_m: tuple[float, float] = (0.0, 0.0)
    """(y, z) offset of both CCDs from the TOF centre in rig axes, metres."""
    noise: bool = True
    """Apply the sensor noise models (False: ideal TOF depth and colour)."""


def pinhole_K(width: int, height: int, hfov_deg: float, vfov_deg: float | None = None) -> np.ndarray:
    """(3, 3) intrinsics with the principal point at the image centre; ``vfov_deg`` None
    gives square pixels."""
    fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    fy = fx if vfov_deg is None else (height / 2.0) / math.tan(math.radians(vfov_deg) / 2.0)
    return np.array([[fx, 0.0, width / 2.0], [0.0, fy, height / 2.0], [0.0, 0.0, 1.0]])


def camera_K(config: RigConfig, name: str) -> np.ndarray:
    """(3, 3) intrinsics of camera ``name`` (``ccd_left``, ``ccd_right``, ``tof``), pixels."""
    if name == "tof":
        t = config.tof
        return pinhole_K(t.width, t.height, t.hfov_deg, t.vfov_deg)
    if name in ("ccd_left", "ccd_right"):
        c = config.ccd
        return pinhole_K(c.width, c.height, c.hfov_deg)
    raise UnknownNameError("camera", name, CAMERA_NAMES)


def camera_size(config: RigConfig, name: str) -> tuple[int, int]:
    """(width, height) of camera ``name``, pixels."""
    if name == "tof":
        return config.tof.width, config.tof.height
    if name in ("ccd_left", "ccd_right"):
        return config.ccd.width, config.ccd.height
    raise UnknownNameError("camera", name, CAMERA_NAMES)


def T_rig_cam(config: RigConfig, name: str) -> np.ndarray:
    """(4, 4) pose of camera ``name`` in the rig frame (OpenCV axes), metres."""
    T = np.eye(4)
    if name == "tof":
        return T
    if name not in ("ccd_left", "ccd_right"):
        raise UnknownNameError("camera", name, CAMERA_NAMES)
    sign = -1.0 if name == "ccd_left" else 1.0
    T[:3, 3] = (sign * config.baseline_m / 2.0, *config.ccd_offset_m)
    return T
