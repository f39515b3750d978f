"""Registration of the TOF depth to a CCD: back-project, transform by the rig calibration,
project, keep the nearest surface per pixel (a z-buffer), fill only sampling holes.

The TOF (176 x 144) is about 4 times coarser than a CCD (640 x 480), so each TOF pixel is
split into 4 x 4 samples (bilinear inside a surface, nearest across depth steps) before
projection, instead of one CCD pixel per TOF pixel. ``cv2.registerDepth`` does the point-wise projection (one pixel per
point; with ``depthDilation`` 2 x 2), leaves 3 of 4 CCD pixels empty at this ratio, crashes
(segfault, OpenCV 5.1) when given an upsampled input larger than its output, and takes
~6 ms per call here; the z-buffer is therefore numpy (``np.minimum.at``) and the tests
check this module against ``cv2.registerDepth`` where both define a depth.
"""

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


def register(depth_tof: np.ndarray, K_tof: np.ndarray, K_dst: np.ndarray,
             T_dst_tof: np.ndarray, size: tuple[int, int], *, upsample: int = 4,
             jump_m: float = 0.08, fill: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """TOF depth (h, w) (NaN invalid) -> (registered, zbuf): planar depth (H, W) float32
    in the destination camera (NaN unknown), sampling holes filled, and the z-buffer
    before filling (for visibility tests). ``size`` is (width, height).

    Each TOF pixel is split into ``upsample`` x ``upsample`` samples (``upsample_depth``)
    so that a surface covers every destination pixel it spans; each sample is
    back-projected, moved by ``T_dst_tof``, projected and z-buffered."""
    d = upsample_depth(depth_tof, upsample, jump_m=jump_m)
    Ku = scaled_K(K_tof, upsample)
    hh, ww = d.shape
    xs = ((np.arange(ww, dtype=np.float32) - np.float32(Ku[0, 2])) / np.float32(Ku[0, 0]))
    ys = ((np.arange(hh, dtype=np.float32) - np.float32(Ku[1, 2])) / np.float32(Ku[1, 1]))
    R, t = T_dst_tof[:3, :3], T_dst_tof[:3, 3]
    f32 = np.float32
    if np.allclose(R, np.eye(3), atol=1e-12) and t[1] == 0.0 and t[2] == 0.0:
        # rectified rig, baseline along x: u = fx (x/z + tx/z) + cx and v = fy y/z + cy,
        # so rows keep their row and only the parallax fx tx / z depends on depth
        u = (f32(K_dst[0, 0]) * xs + f32(K_dst[0, 2]))[None, :] + f32(K_dst[0, 0] * t[0]) / d
        v = (f32(K_dst[1, 1]) * ys + f32(K_dst[1, 2]))[:, None]
        zb = zbuffer(u, v, d, size)
    else:
        u, v, qz = project_xyz(xs[None, :] * d, ys[:, None] * d, d, T_dst_tof, K_dst)
        zb = zbuffer(u, v, qz, size)  # NaN depths (invalid samples) are dropped there
    reg = fill_sampling_holes(zb, jump_m=jump_m) if fill else zb
    return reg, zb


def visible(points: np.ndarray, T_dst_src: np.ndarray, K_dst: np.ndarray, zbuf: np.ndarray,
            *, tol_m: float = 0.02, tol_rel: float = 0.01
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which of the (N, 3) source-frame points the destination camera sees: inside the
    image and not behind the z-buffer (within tol_m + tol_rel * z). Returns (seen (N,)
    bool, column (N,) int, row (N,) int)."""
    H, W = zbuf.shape
    u, v, z = project_points(points, T_dst_src, K_dst)
    ui = np.rint(np.nan_to_num(u, nan=-1.0)).astype(np.int64)
    vi = np.rint(np.nan_to_num(v, nan=-1.0)).astype(np.int64)
    inside = np.isfinite(z) & (z > 0) & (ui >= 0) & (ui < W) & (vi >= 0) & (vi < H)
    uc = np.clip(ui, 0, W - 1)
    vc = np.clip(vi, 0, H - 1)
    zb = zbuf[vc, uc]
    seen = inside & np.isfinite(zb) & (z <= zb + tol_m + tol_rel * z)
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
    for k, (T, K, img, K_zb, zb) in enumerate(views):
        seen, _, _ = visible(points, T, K_zb, zb)
        take = np.flatnonzero(seen & (source < 0))
        u, v, _ = project_points(points[take], T, K)
        H, W = img.shape[:2]
        uc = np.clip(np.rint(u), 0, W - 1).astype(np.int64)
        vc = np.clip(np.rint(v), 0, H - 1).astype(np.int64)
        colours[take] = img[vc, uc]
        source[take] = k
    return colours, source
