"""A plain reference copy of ``pfmf.sim.registration``'s sensor path, kept unchanged so that
``test_sim_rig_reference.py`` can check the optimised module byte for byte (same draws,
same float operations). Not used by the package."""

from __future__ import annotations

import cv2
import numpy as np


def project_points(points: np.ndarray, T_dst_src: np.ndarray, K_dst: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 3) points in the source frame -> (u, v) float pixel coordinates (N,), (N,) and
    planar depth z (N,) in the destination camera (u, v NaN behind the camera)."""
    p = np.asarray(points, dtype=np.float32)
    return project_xyz(p[:, 0], p[:, 1], p[:, 2], T_dst_src, K_dst)


def project_xyz(x: np.ndarray, y: np.ndarray, z: np.ndarray, T_dst_src: np.ndarray,
                K_dst: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``project_points`` on coordinate arrays of any (equal) shape, element-wise."""
    R = T_dst_src[:3, :3]
    t = T_dst_src[:3, 3]
    f = np.float32
    if np.allclose(R, np.eye(3), atol=1e-12):  # rectified rig: translation only
        qx, qy, qz = x + f(t[0]), y + f(t[1]), z + f(t[2])
    else:
        qx = f(R[0, 0]) * x + f(R[0, 1]) * y + f(R[0, 2]) * z + f(t[0])
        qy = f(R[1, 0]) * x + f(R[1, 1]) * y + f(R[1, 2]) * z + f(t[1])
        qz = f(R[2, 0]) * x + f(R[2, 1]) * y + f(R[2, 2]) * z + f(t[2])
    inv = np.where(qz > 1e-6, f(1.0) / qz, f(np.nan))
    u = qx * inv * f(K_dst[0, 0]) + f(K_dst[0, 2])
    v = qy * inv * f(K_dst[1, 1]) + f(K_dst[1, 2])
    return u, v, qz


def zbuffer(u: np.ndarray, v: np.ndarray, z: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Nearest depth per pixel: pixel coordinates and depths (broadcastable shapes) -> (H, W)
    float32, NaN where no point lands. ``size`` is (width, height)."""
    W, H = size
    u, v, z = np.broadcast_arrays(u, v, z)
    ok = (u >= -0.5) & (u < W - 0.5) & (v >= -0.5) & (v < H - 0.5) & (z > 0)  # NaN: False
    # u >= -0.5, so truncation of u + 0.5 is rounding to the nearest pixel
    key = (v[ok] + np.float32(0.5)).astype(np.int32) * np.int32(W)
    key += (u[ok] + np.float32(0.5)).astype(np.int32)
    buf = np.full(W * H, np.inf, dtype=np.float32)
    np.minimum.at(buf, key, z[ok].astype(np.float32, copy=False))
    buf[buf == np.inf] = np.nan
    return buf.reshape(H, W)


def fill_sampling_holes(depth: np.ndarray, *, jump_m: float, rel: float = 0.04,
                        min_neighbours: int = 6) -> np.ndarray:
    """Fill a NaN pixel with the mean of its valid 8-neighbours when at least
    ``min_neighbours`` are valid and they span less than ``jump_m + rel * depth`` (a gap
    between samples of one noisy surface, not an occlusion shadow or an edge). One pass."""
    valid = np.isfinite(depth)
    holes = np.flatnonzero(~valid)
    out = depth.astype(np.float32, copy=True)
    if holes.size == 0:
        return out
    d0 = np.where(valid, depth, np.float32(0.0))
    # at a NaN pixel the 3 x 3 box sums are the sums over its 8 neighbours
    cnt = cv2.boxFilter(valid.view(np.uint8), cv2.CV_16U, (3, 3), normalize=False,
                        borderType=cv2.BORDER_CONSTANT).reshape(-1)[holes]
    holes, cnt = holes[cnt >= min_neighbours], cnt[cnt >= min_neighbours]
    if holes.size == 0:
        return out
    kernel = np.ones((3, 3), np.uint8)
    tot = cv2.boxFilter(d0, -1, (3, 3), normalize=False,
                        borderType=cv2.BORDER_CONSTANT).reshape(-1)[holes]
    hi = cv2.dilate(d0, kernel).reshape(-1)[holes]
    lo = cv2.erode(np.where(valid, depth, np.float32(1e6)), kernel).reshape(-1)[holes]
    mean = tot / cnt
    ok = (hi - lo) < jump_m + rel * mean
    out.reshape(-1)[holes[ok]] = mean[ok]
    return out


def scaled_K(K: np.ndarray, sx: float, sy: float | None = None) -> np.ndarray:
    """(3, 3) intrinsics of the same camera with an image ``sx`` (``sy``) times as wide
    (high); pixel centres at integer coordinates, as ``cv2.resize`` maps them."""
    sy = sx if sy is None else sy
    Ks = np.array(K, dtype=np.float64)
    Ks[0, 0] *= sx
    Ks[1, 1] *= sy
    Ks[0, 2] = sx * (K[0, 2] + 0.5) - 0.5
    Ks[1, 2] = sy * (K[1, 2] + 0.5) - 0.5
    return Ks


def upsample_depth(depth: np.ndarray, factor: int, *, jump_m: float) -> np.ndarray:
    """(h, w) depth (NaN invalid) -> (h*f, w*f): bilinear where the 3 x 3 neighbourhood is
    valid and spans less than ``jump_m`` (inside a surface), the nearest TOF pixel
    elsewhere (no blending across depth steps or into invalid pixels)."""
    if factor == 1:
        return depth.astype(np.float32, copy=True)
    h, w = depth.shape
    size = (w * factor, h * factor)
    valid = np.isfinite(depth)
    kernel = np.ones((3, 3), np.uint8)
    hi = cv2.dilate(np.where(valid, depth, np.float32(1e6)), kernel)
    lo = cv2.erode(np.where(valid, depth, np.float32(-1e6)), kernel)
    rough = ((hi - lo) >= jump_m).astype(np.uint8)
    near = cv2.resize(depth.astype(np.float32), size, interpolation=cv2.INTER_NEAREST)
    lin = cv2.resize(np.where(valid, depth, np.float32(0.0)), size,
                     interpolation=cv2.INTER_LINEAR)
    r = cv2.resize(rough, size, interpolation=cv2.INTER_NEAREST)
    # bilinear samples near a rough TOF pixel may mix in a neighbour: nearest there too
    r = cv2.dilate(r, np.ones((factor + 1, factor + 1), np.uint8))
    return np.where(r.astype(bool), near, lin)


def _splat(key_u: np.ndarray, key_v: np.ndarray, z: np.ndarray, size: tuple[int, int],
           footprint: int) -> np.ndarray:
    """Z-buffer of samples at integer pixel (key_u, key_v) (footprint 1) or at the
    top-left pixel (floor) of a 2 x 2 footprint (footprint 2); (H, W), NaN empty."""
    W, H = size
    if footprint == 1:
        buf = np.full(W * H, np.inf, dtype=np.float32)
        np.minimum.at(buf, key_v * np.int32(W) + key_u, z)
        buf = buf.reshape(H, W)
    else:  # footprint 2: a padded buffer, then a 2 x 2 minimum (a z-buffered splat)
        buf = np.full((H + 1) * (W + 1), np.inf, dtype=np.float32)
        np.minimum.at(buf, (key_v + 1) * np.int32(W + 1) + key_u + 1, z)
        buf = cv2.erode(buf.reshape(H + 1, W + 1), np.ones((2, 2), np.uint8),
                        anchor=(1, 1), borderType=cv2.BORDER_CONSTANT,
                        borderValue=np.inf)[1:, 1:]
    buf = np.ascontiguousarray(buf)
    buf[buf == np.inf] = np.nan
    return buf


def register(depth_tof: np.ndarray, K_tof: np.ndarray, K_dst: np.ndarray,
             T_dst_tof: np.ndarray, size: tuple[int, int], *, upsample: int = 2,
             footprint: int = 2, jump_m: float = 0.08, fill: bool = True
             ) -> tuple[np.ndarray, np.ndarray]:
    """TOF depth (h, w) (NaN invalid) -> (registered, zbuf): planar depth (H, W) float32
    in the destination camera (NaN unknown), sampling holes filled, and the z-buffer
    before filling (for visibility tests). ``size`` is (width, height).

    Each TOF pixel is split into ``upsample`` x ``upsample`` samples (``upsample_depth``:
    bilinear inside a surface, nearest across steps); each sample is back-projected, moved
    by ``T_dst_tof``, projected and z-buffered over a ``footprint`` x ``footprint`` pixel
    splat (1 or 2) so that a surface covers every destination pixel it spans (the CCD has
    about 4 x 4 pixels per TOF pixel: 2 x 2 samples, 2 x 2 splats)."""
    if footprint not in (1, 2):
        raise ValueError(f"footprint must be 1 or 2, got {footprint!r}")
    W, H = size
    d = upsample_depth(depth_tof, upsample, jump_m=jump_m)
    Ku = scaled_K(K_tof, upsample)
    hh, ww = d.shape
    xs = ((np.arange(ww, dtype=np.float32) - np.float32(Ku[0, 2])) / np.float32(Ku[0, 0]))
    ys = ((np.arange(hh, dtype=np.float32) - np.float32(Ku[1, 2])) / np.float32(Ku[1, 1]))
    R, t = T_dst_tof[:3, :3], T_dst_tof[:3, 3]
    f32 = np.float32
    # pixel index = floor(coordinate + shift): nearest pixel (footprint 1) or the top-left
    # pixel of the 2 x 2 splat; valid indices are [lo, W - 1]
    shift, lo = (f32(0.5), 0) if footprint == 1 else (f32(0.0), -1)
    if np.allclose(R, np.eye(3), atol=1e-12) and t[1] == 0.0 and t[2] == 0.0:
        # rectified rig, baseline along x: u = fx (x/z + tx/z) + cx and v = fy y/z + cy,
        # so rows keep their row and only the parallax fx tx / z depends on depth
        v = f32(K_dst[1, 1]) * ys + f32(K_dst[1, 2]) + shift
        rows = np.flatnonzero((v >= lo) & (v < H))  # sample rows that land in the image
        d = d[rows]
        u = ((f32(K_dst[0, 0]) * xs + f32(K_dst[0, 2]) + shift)[None, :]
             + f32(K_dst[0, 0] * t[0]) / d)
        ok = (u >= lo) & (u < W)  # NaN (invalid depth) compares False
        ku = np.floor(u[ok]).astype(np.int32)
        kv = np.broadcast_to(np.floor(v[rows]).astype(np.int32)[:, None], u.shape)[ok]
        zb = _splat(ku, kv, d[ok], size, footprint)
    else:
        u, v, qz = project_xyz(xs[None, :] * d, ys[:, None] * d, d, T_dst_tof, K_dst)
        u, v = u + shift, v + shift
        ok = (u >= lo) & (u < W) & (v >= lo) & (v < H) & (qz > 0)
        zb = _splat(np.floor(u[ok]).astype(np.int32), np.floor(v[ok]).astype(np.int32),
                    qz[ok], size, footprint)
    reg = fill_sampling_holes(zb, jump_m=jump_m) if fill else zb
    return reg, zb


def visible(points: np.ndarray, T_dst_src: np.ndarray, K_dst: np.ndarray, zbuf: np.ndarray,
            *, tol_m: float = 0.02, tol_rel: float = 0.01
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which of the (N, 3) source-frame points the destination camera sees: inside the
    image and not behind the z-buffer (within tol_m + tol_rel * z). Returns (seen (N,)
    bool, column (N,) int, row (N,) int; columns and rows clipped into the image)."""
    H, W = zbuf.shape
    u, v, z = project_points(points, T_dst_src, K_dst)
    inside = (u >= -0.5) & (u < W - 0.5) & (v >= -0.5) & (v < H - 0.5)  # NaN: False
    uc = np.clip(np.where(inside, u, 0.0) + 0.5, 0, W - 1).astype(np.int32)
    vc = np.clip(np.where(inside, v, 0.0) + 0.5, 0, H - 1).astype(np.int32)
    zb = zbuf[vc, uc]
    seen = inside & (z <= zb + tol_m + tol_rel * z)  # NaN z-buffer: False
    return seen, uc, vc


def colour_points(points: np.ndarray, *, views: list[tuple]) -> tuple[np.ndarray, np.ndarray]:
    """Colour (N, 3) TOF-frame points from the first camera of ``views`` that sees each.

    ``views``: [(T_cam_tof (4, 4), K (3, 3), image (H, W, 3) uint8, K_zbuf (3, 3),
    zbuf (h, w)), ...]; the z-buffer may be smaller than the image (its own intrinsics).
    Returns (colours (N, 3) uint8, source (N,) int8: index of the view, -1 for none).
    """
    n = len(points)
    colours = np.zeros((n, 3), np.uint8)
    source = np.full(n, -1, np.int8)
    todo = np.arange(n)
    for k, (T, K, img, K_zb, zb) in enumerate(views):
        seen, uc, vc = visible(points[todo], T, K_zb, zb)
        take = todo[seen]
        if zb.shape != img.shape[:2] or not np.array_equal(K, K_zb):
            u, v, _ = project_points(points[take], T, K)
            H, W = img.shape[:2]
            uc = np.clip(u + 0.5, 0, W - 1).astype(np.int32)
            vc = np.clip(v + 0.5, 0, H - 1).astype(np.int32)
        else:
            uc, vc = uc[seen], vc[seen]
        colours[take] = img[vc, uc]
        source[take] = k
        todo = todo[~seen]
    return colours, source
