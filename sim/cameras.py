"""The rig's two kinds of camera as frozen parameters: the time-of-flight camera and the
CCD colour camera (size, field of view, and what the sensor models in ``sim.noise`` use).
``sim.rig.RigConfig`` puts one TOF and two CCDs together.
"""

from __future__ import annotations

from dataclasses import dataclass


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
    """Depth noise standard deviation at the reference amplitude, metres (it grows as
    sqrt(A_ref / A): the returned signal's own shot noise dominates indoors)."""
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
    hfov_deg: float = 40.0
    """Horizontal field of view, degrees (square pixels, centred principal point); a little
    narrower than the TOF's so that registered depth covers the image beyond ~1.4 m."""
    full_well_e: float = 6000.0
    """Electrons at the brightest linear level (saturation) at gain 1, electrons."""
    exposure: float = 1.0
    """Relative exposure time (1 = nominal, set for the ``normal`` room)."""
    gain: float = 1.0
    """Analogue gain (amplifies signal, shot and read noise alike), dimensionless."""
    read_noise_e: float = 12.0
    """Read noise standard deviation, electrons."""
    black_level_dn: float = 0.0
    """Offset added before quantisation, 8-bit digital numbers (0: black level removed)."""
    bayer: bool = True
    """An RGGB Bayer colour filter: one colour (and one noise draw) per photosite, then
    demosaiced (edge-aware) to BGR; False: three independent values per pixel."""
    gamma: float = 1.0
    """Response exponent: the renderer's output is linearised as value ** gamma and the
    camera encodes linear signal ** (1 / gamma). 1: a linear machine-vision CCD, and
    MuJoCo's shading is linear in the lights (8-bit value proportional to irradiance)."""
