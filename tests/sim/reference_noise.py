"""A plain reference copy of ``pfmf.sim.noise``'s sensor path, kept unchanged so that
``test_sim_rig_reference.py`` can check the optimised module byte for byte (same draws,
same float operations). Not used by the package."""

from __future__ import annotations

import cv2
import numpy as np
from pfmf.sim.cameras import CcdConfig, TofConfig


def _norm_ppf(p: np.ndarray) -> np.ndarray:
    """Inverse standard normal CDF (Acklam's rational approximation, |rel. error| < 1.2e-9)."""
    a = (-3.969683028665376e01, 2.209460984245205e02, -2.759285104469687e02,
         1.383577518672690e02, -3.066479806614716e01, 2.506628277459239e00)
    b = (-5.447609879822406e01, 1.615858368580409e02, -1.556989798598866e02,
         6.680131188771972e01, -1.328068155288572e01)
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e00,
         -2.549732539343734e00, 4.374664141464968e00, 2.938163982698783e00)
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00,
         3.754408661907416e00)
    p = np.asarray(p, dtype=np.float64)
    x = np.empty_like(p)
    lo, hi = p < 0.02425, p > 1 - 0.02425
    mid = ~(lo | hi)
    q = p[mid] - 0.5
    r = q * q
    x[mid] = ((((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
              / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1))
    for sel, sign, pp in ((lo, 1.0, p[lo]), (hi, -1.0, 1 - p[hi])):
        q = np.sqrt(-2 * np.log(pp))
        x[sel] = sign * ((((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
                         / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1))
    return x


def normal_table() -> np.ndarray:
    """(65536,) float32 standard normal quantiles at the midpoints (k + 0.5) / 65536."""
    return _norm_ppf((np.arange(65536) + 0.5) / 65536).astype(np.float32)


def standard_normal(rng: np.random.Generator, shape, table: np.ndarray) -> np.ndarray:
    """Standard normal draws of ``shape`` (float32) through ``table`` (``normal_table()``)."""
    return table[rng.integers(0, 65536, size=shape, dtype=np.uint16)]


# --- CCD -------------------------------------------------------------------------------------
def linearise_table(gamma: float) -> np.ndarray:
    """(256,) float32: 8-bit rendered value -> linear radiance in [0, 1] (display ^ gamma)."""
    return ((np.arange(256) / 255.0) ** gamma).astype(np.float32)


def ccd_radiance(raw: np.ndarray, *, boost: float, table: np.ndarray,
                 gamma: float) -> np.ndarray:
    """(H, W, 3) uint8 render under lights scaled by ``boost`` -> (H, W, 3) float32 linear
    radiance of the true lighting (the renderer is linear in the lights)."""
    lin = table[raw]
    if boost != 1.0:
        lin *= np.float32(boost ** -gamma)
    return lin


def ccd_kernel(radiance: np.ndarray, z: np.ndarray | None, ccd: CcdConfig) -> np.ndarray:
    """Linear radiance (float32, any shape) and standard normals ``z`` (broadcastable, or
    None for no noise) -> uint8 image values.

    electrons = radiance * full_well * exposure; noise sigma = sqrt(electrons + read^2)
    (Gaussian approximation of the Poisson shot noise plus the read noise); signal =
    gain * electrons / full_well, clipped at saturation, gamma-encoded, quantised.
    """
    e = np.asarray(radiance, dtype=np.float32) * np.float32(ccd.full_well_e * ccd.exposure)
    if z is not None:
        sigma = np.sqrt(e + np.float32(ccd.read_noise_e ** 2))
        e = e + sigma * z
    s = np.clip(e * np.float32(ccd.gain / ccd.full_well_e), 0.0, 1.0)
    if ccd.gamma != 1.0:
        s = s ** np.float32(1.0 / ccd.gamma)
    return np.clip(np.floor(255.0 * s + ccd.black_level_dn + 0.5), 0, 255).astype(np.uint8)


#: number of quantiles of the standard normal in a CCD noise table (8 bits)
CCD_Z_LEVELS = 256


def ccd_table(ccd: CcdConfig, *, boost: float, lin_table: np.ndarray,
              noise: bool) -> np.ndarray:
    """``ccd_kernel`` tabulated over every rendered value (256) and, with ``noise``, every
    one of ``CCD_Z_LEVELS`` normal quantiles: (256, L) or (256,) uint8. The camera model
    is a function of (rendered value, normal draw) only, so a table look-up applies it
    exactly to a whole image (the quantiles rescaled to unit variance; tails truncated at
    2.8 sigma)."""
    rad = ccd_radiance(np.arange(256, dtype=np.uint8), boost=boost, table=lin_table,
                       gamma=ccd.gamma)
    if not noise:
        return ccd_kernel(rad, None, ccd)
    z = _norm_ppf((np.arange(CCD_Z_LEVELS) + 0.5) / CCD_Z_LEVELS)
    z = (z / z.std()).astype(np.float32)
    return ccd_kernel(rad[:, None], z[None, :], ccd)


def ccd_apply(raw: np.ndarray, table: np.ndarray, zi: np.ndarray | None) -> np.ndarray:
    """uint8 render (H, W, 3) or mosaic (H, W) -> camera values through ``ccd_table``;
    ``zi`` (same shape) uint8 normal-quantile indices (None: the noise-free table)."""
    if zi is None:
        return cv2.LUT(np.ascontiguousarray(raw), table)
    idx = np.ascontiguousarray(raw).astype(np.uint16)
    idx <<= 8
    idx |= zi
    return np.take(table.reshape(-1), idx)  # one gather over a contiguous index


def ccd_noise(rng: np.random.Generator, raw: np.ndarray, table: np.ndarray) -> np.ndarray:
    """The camera image of render ``raw`` with shot and read noise (uniform quantile
    indices, one random byte per value drawn from ``rng``, then ``ccd_apply``)."""
    zi = np.frombuffer(rng.bytes(raw.size), dtype=np.uint8).reshape(raw.shape)
    return ccd_apply(raw, table, zi)


def bayer_mosaic(bgr: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 BGR -> (H, W) uint8 RGGB Bayer mosaic: each photosite keeps the one
    colour its filter passes (R at even rows and columns, B at odd ones, G elsewhere)."""
    m = np.empty(bgr.shape[:2], np.uint8)
    m[0::2, 0::2] = bgr[0::2, 0::2, 2]
    m[0::2, 1::2] = bgr[0::2, 1::2, 1]
    m[1::2, 0::2] = bgr[1::2, 0::2, 1]
    m[1::2, 1::2] = bgr[1::2, 1::2, 0]
    return m


def demosaic(mosaic: np.ndarray) -> np.ndarray:
    """(H, W) uint8 RGGB mosaic -> (H, W, 3) uint8 BGR (OpenCV's edge-aware demosaicing;
    OpenCV names this layout ``BayerBG``)."""
    return cv2.cvtColor(mosaic, cv2.COLOR_BayerBG2BGR_EA)


# --- TOF -------------------------------------------------------------------------------------
def ray_norms(K: np.ndarray, width: int, height: int) -> np.ndarray:
    """(h, w) float32 length of the ray (x/z, y/z, 1) through each pixel centre."""
    u = (np.arange(width) - K[0, 2]) / K[0, 0]
    v = (np.arange(height) - K[1, 2]) / K[1, 1]
    return np.sqrt(1.0 + u[None, :] ** 2 + v[:, None] ** 2).astype(np.float32)


def backproject(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(h, w) planar depth (metres) -> (h, w, 3) float32 points in the camera frame."""
    pts = cv2.depthTo3d(np.ascontiguousarray(depth, dtype=np.float32), K.astype(np.float64))
    return pts[:, :, :3]


def depth_gradient(depth: np.ndarray, *, jump_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(gx, gy) (h, w) float32 depth change per pixel along u and v: central differences,
    one-sided next to a depth step (> ``jump_m``), 0 where neither side is smooth."""
    out = []
    for axis in (1, 0):
        d = np.moveaxis(depth.astype(np.float32), axis, -1)
        diff = d[..., 1:] - d[..., :-1]
        nxt = np.full_like(d, np.inf)
        prv = np.full_like(d, np.inf)
        nxt[..., :-1] = diff
        prv[..., 1:] = diff
        ok_n = np.abs(nxt) < jump_m
        ok_p = np.abs(prv) < jump_m
        g = np.where(ok_n & ok_p, 0.5 * (nxt + prv),
                     np.where(ok_n, nxt, np.where(ok_p, prv, 0.0)))
        out.append(np.ascontiguousarray(np.moveaxis(g, -1, axis), dtype=np.float32))
    return out[0], out[1]


def cos_incidence(depth: np.ndarray, K: np.ndarray, *, jump_m: float = 0.08) -> np.ndarray:
    """(h, w) float32 |cos| of the angle between each pixel's ray and the surface normal.

    The normal is the cross product of the surface tangents dP/du = gx * ray + z * (1/fx,
    0, 0) and dP/dv = gy * ray + z * (0, 1/fy, 0), from the depth gradient (one-sided at
    depth steps, so an edge pixel keeps the normal of its own surface). NaN-free input.
    """
    h, w = depth.shape
    gx, gy = depth_gradient(depth, jump_m=jump_m)
    rx = ((np.arange(w) - K[0, 2]) / K[0, 0]).astype(np.float32)[None, :]
    ry = ((np.arange(h) - K[1, 2]) / K[1, 1]).astype(np.float32)[:, None]
    z = depth.astype(np.float32)
    ax, ay, az = gx * rx + z / np.float32(K[0, 0]), gx * ry, gx   # dP/du
    bx, by, bz = gy * rx, gy * ry + z / np.float32(K[1, 1]), gy   # dP/dv
    nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    dot = np.abs(nx * rx + ny * ry + nz)
    norm = np.sqrt(nx * nx + ny * ny + nz * nz) * np.sqrt(rx * rx + ry * ry + 1.0)
    return np.clip(dot / np.maximum(norm, np.float32(1e-20)), 0.0, 1.0).astype(np.float32)


def tof_amplitude(depth: np.ndarray, nir_albedo: np.ndarray, cos_inc: np.ndarray,
                  rays: np.ndarray) -> np.ndarray:
    """(h, w) float32 returned amplitude = albedo * cos(incidence) / range^2 (1 = white
    facing the camera at 1 m); 0 where there is no surface (NaN depth)."""
    r = depth * rays
    a = nir_albedo * cos_inc / np.maximum(r * r, 1e-6)
    return np.where(np.isfinite(depth), a, 0.0).astype(np.float32)


def tof_sigma(amplitude: np.ndarray, tof: TofConfig) -> np.ndarray:
    """(h, w) float32 depth noise standard deviation along the ray:
    sigma_ref * sqrt(A_ref / A), capped at sigma_max (the phase noise of a
    continuous-wave TOF goes as sqrt(B) / A with B the collected light; with its own
    active illumination dominating B ~ A)."""
    s = tof.sigma_ref_m * np.sqrt(tof.amplitude_ref / np.maximum(amplitude, 1e-9))
    return np.minimum(s, tof.sigma_max_m).astype(np.float32)


def depth_steps(depth: np.ndarray, tof: TofConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(near, far, is_step): min and max of the 3 x 3 neighbourhood (far for no surface)
    and whether they differ by more than ``flying_jump_m``."""
    far_fill = np.float32(2.0 * tof.max_range_m)
    d = np.where(np.isfinite(depth), depth, far_fill).astype(np.float32)
    kernel = np.ones((3, 3), np.uint8)
    near = cv2.erode(d, kernel)
    far = cv2.dilate(d, kernel)
    return near, far, (far - near) > tof.flying_jump_m


def tof_kernel(depth: np.ndarray, amplitude: np.ndarray, rays: np.ndarray, tof: TofConfig, *,
               z: np.ndarray | None, u_fly: np.ndarray | None,
               mix: np.ndarray | None) -> np.ndarray:
    """Ideal planar depth (h, w) (NaN: no surface) and draws (normals ``z``, uniforms
    ``u_fly`` and ``mix``; all None = no noise) -> measured depth, NaN where invalid.

    Flying pixels: at a depth step, with probability ``flying_fraction``, the pixel mixes
    the near and far surfaces along its ray. Invalid: amplitude below ``min_amplitude`` or
    range outside [min_range, max_range].
    """
    out = depth.astype(np.float32, copy=True)
    if z is not None:
        out += tof_sigma(amplitude, tof) * z / rays  # noise along the ray, as planar z
        near, far, step = depth_steps(depth, tof)
        fly = step & (u_fly < tof.flying_fraction) & (far < tof.max_range_m * 1.5)
        out = np.where(fly, near + mix * (far - near), out)
    r = out * rays
    valid = (amplitude >= tof.min_amplitude) & (r >= tof.min_range_m) & (r <= tof.max_range_m)
    return np.where(valid & np.isfinite(out), out, np.float32(np.nan)).astype(np.float32)


def tof_noise(rng: np.random.Generator, depth: np.ndarray, amplitude: np.ndarray,
              rays: np.ndarray, tof: TofConfig, *, table: np.ndarray) -> np.ndarray:
    """Measured TOF depth with amplitude-dependent noise and flying pixels (draws from
    ``rng``: normals, then two uniform fields)."""
    z = standard_normal(rng, depth.shape, table)
    u_fly = rng.random(depth.shape, dtype=np.float32)
    mix = rng.random(depth.shape, dtype=np.float32)
    return tof_kernel(depth, amplitude, rays, tof, z=z, u_fly=u_fly, mix=mix)
