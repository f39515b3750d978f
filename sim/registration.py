"""Registration of the TOF depth to a CCD: back-project, transform by the rig calibration,
project, keep the nearest surface per pixel (a z-buffer), fill only sampling holes.

The TOF (176 x 144) is about 4 times coarser than a CCD (640 x 480), so each TOF pixel is
split into 2 x 2 samples (bilinear inside a surface, nearest across depth steps), each
z-buffered over a 2 x 2 pixel splat, rather than one CCD pixel per TOF pixel.
``cv2.registerDepth`` projects point-wise (one pixel per point; with ``depthDilation``
2 x 2), which leaves 3 of 4 CCD pixels empty at this ratio, and crashes on an upsampled
input larger than its output; the z-buffer is therefore numpy (``np.minimum.at``), and the
tests check this module against ``cv2.registerDepth`` where both define a depth (timings:
``docs/results/benchmarks.md``).
"""

from __future__ import annotations

import cv2
import numpy as np


def _is_identity(R: np.ndarray) -> bool:
    """``np.allclose(R, np.eye(3), atol=1e-12)`` for a (3, 3) rotation, without its
    general-purpose overhead (the same test: |R - I| <= 1e-12 + 1e-5 |I| everywhere)."""
    eye = np.eye(3)
    return bool(np.all(np.abs(np.asarray(R, dtype=np.float64) - eye) <= 1e-12 + 1e-5 * eye))


def project_points(points: np.ndarray, T_dst_src: np.ndarray, K_dst: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 3) points in the source frame -> (u, v) float pixel coordinates (N,), (N,) and
    planar depth z (N,) in the destination camera (u, v NaN behind the camera)."""
    p = np.asarray(points, dtype=np.float32)
    return project_xyz(p[:, 0], p[:, 1], p[:, 2], T_dst_src, K_dst)


def project_xyz(x: np.ndarray, y: np.ndarray, z: np.ndarray, T_dst_src: np.ndarray,
                K_dst: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``project_points`` on coordinate arrays of any (equal) shape, element-wise."""
    qx, qy, qz = _transform(x, y, z, T_dst_src)
    return _pixels(qx, qy, qz, K_dst)


def _transform(x: np.ndarray, y: np.ndarray, z: np.ndarray, T_dst_src: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coordinates in the source frame -> (x, y, z) in the destination frame (float32)."""
    R = T_dst_src[:3, :3]
    t = T_dst_src[:3, 3]
    f = np.float32
    if _is_identity(R):  # rectified rig: translation only
        return x + f(t[0]), y + f(t[1]), z + f(t[2])
    qx = f(R[0, 0]) * x + f(R[0, 1]) * y + f(R[0, 2]) * z + f(t[0])
    qy = f(R[1, 0]) * x + f(R[1, 1]) * y + f(R[1, 2]) * z + f(t[1])
    qz = f(R[2, 0]) * x + f(R[2, 1]) * y + f(R[2, 2]) * z + f(t[2])
    return qx, qy, qz


def _pixels(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, K_dst: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Destination-frame coordinates -> (u, v, z) pixels and planar depth (u, v NaN
    behind the camera)."""
    f = np.float32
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
    between samples of one noisy surface, not an occlusion shadow or an edge). One pass.

    The sums are one box filter over the image; the neighbours' span is gathered at the
    candidate holes only (a minimum and a maximum do not depend on the order)."""
    out = depth.astype(np.float32, copy=True)
    valid = np.isfinite(out)
    H, W = out.shape
    # at a NaN pixel the 3 x 3 box sums are the sums over its 8 neighbours
    cnt = cv2.boxFilter(valid.view(np.uint8), cv2.CV_16U, (3, 3), normalize=False,
                        borderType=cv2.BORDER_CONSTANT)
    holes = np.flatnonzero(~valid)
    holes = holes[cnt.reshape(-1)[holes] >= min_neighbours]
    if holes.size == 0:
        return out
    cnt = cnt.reshape(-1)[holes]
    d0 = out.copy()
    if np.isinf(d0).any():
        d0[~valid] = 0.0
    else:
        cv2.patchNaNs(d0, 0.0)
    tot = cv2.boxFilter(d0, -1, (3, 3), normalize=False,
                        borderType=cv2.BORDER_CONSTANT).reshape(-1)[holes]
    # span of the valid neighbours, gathered from a NaN-bordered copy: max with 0 (the
    # hole's own 0 in a 3 x 3 dilation of d0) and min with 1e6 (a 3 x 3 erosion's fill)
    pad = cv2.copyMakeBorder(out, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=float("nan"))
    r, c = np.divmod(holes, W)
    centre = (r + 1) * (W + 2) + (c + 1)
    offsets = np.array([dr * (W + 2) + dc for dr in (-1, 0, 1) for dc in (-1, 0, 1)
                        if dr or dc])
    nb = pad.reshape(-1)[centre[None, :] + offsets[:, None]]  # (8, holes)
    ok_nb = np.isfinite(nb)
    hi = np.where(ok_nb, nb, np.float32(0.0)).max(axis=0)
    lo = np.where(ok_nb, nb, np.float32(1e6)).min(axis=0)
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
    if _is_identity(R) and t[1] == 0.0 and t[2] == 0.0:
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
    p = np.asarray(points, dtype=np.float32)
    q = _transform(p[:, 0], p[:, 1], p[:, 2], T_dst_src)
    return _visible(*_pixels(*q, K_dst), zbuf, tol_m=tol_m, tol_rel=tol_rel)


def _visible(u: np.ndarray, v: np.ndarray, z: np.ndarray, zbuf: np.ndarray, *,
             tol_m: float, tol_rel: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``visible`` from the points' pixel coordinates and depths in the z-buffer's camera."""
    H, W = zbuf.shape
    inside = (u >= -0.5) & (u < W - 0.5) & (v >= -0.5) & (v < H - 0.5)  # NaN: False
    uc = np.clip(np.where(inside, u, 0.0) + 0.5, 0, W - 1).astype(np.int32)
    vc = np.clip(np.where(inside, v, 0.0) + 0.5, 0, H - 1).astype(np.int32)
    zb = np.take(zbuf.reshape(-1), vc * np.int32(W) + uc)
    seen = inside & (z <= zb + tol_m + tol_rel * z)  # NaN z-buffer: False
    return seen, uc, vc


def colour_points(points: np.ndarray, *, views: list[tuple]) -> tuple[np.ndarray, np.ndarray]:
    """Colour (N, 3) TOF-frame points from the first camera of ``views`` that sees each.

    ``views``: [(T_cam_tof (4, 4), K (3, 3), image (H, W, 3) uint8, K_zbuf (3, 3),
    zbuf (h, w)), ...]; the z-buffer may be smaller than the image (its own intrinsics).
    Returns (colours (N, 3) uint8, source (N,) int8: index of the view, -1 for none).
    """
    p = np.asarray(points, dtype=np.float32)
    n = len(p)
    colours = np.zeros((n, 3), np.uint8)
    source = np.full(n, -1, np.int8)
    xyz = [np.ascontiguousarray(p[:, i]) for i in range(3)]
    todo = None  # None: every point
    for k, (T, K, img, K_zb, zb) in enumerate(views):
        q = _transform(*(xyz if todo is None else [c[todo] for c in xyz]), T)
        seen, uc, vc = _visible(*_pixels(*q, K_zb), zb, tol_m=0.02, tol_rel=0.01)
        take = np.flatnonzero(seen) if todo is None else todo[seen]
        H, W = img.shape[:2]
        if zb.shape != img.shape[:2] or not np.array_equal(K, K_zb):
            u, v, _ = _pixels(*(c[seen] for c in q), K)
            uc = np.clip(u + 0.5, 0, W - 1).astype(np.int32)
            vc = np.clip(v + 0.5, 0, H - 1).astype(np.int32)
        else:
            uc, vc = uc[seen], vc[seen]
        colours[take] = np.take(img.reshape(-1, img.shape[2]), vc * np.int32(W) + uc, axis=0)
        source[take] = k
        todo = np.flatnonzero(~seen) if todo is None else todo[~seen]
    return colours, source
