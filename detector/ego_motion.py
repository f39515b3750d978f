"""Image motion caused by the camera's own rotation between two frames (ego-motion).

When a camera turns about its centre, a scene point's pixel moves by the pure-rotation
homography ``H = K R_cur^T R_prev K^-1`` (``R_*`` the camera-to-world rotations of the two
captures, OpenCV camera axes; ``K`` the intrinsics, pixel centres at integer coordinates).
It holds exactly for any depth when the camera only rotates, and for distant points when
it also translates a little (a pan-tilt head whose optical centre sits off its axes).

A tracker told ``H`` before a step can move its state (particles, previous box) with the
image instead of reading the head's motion as the target's: ``detector.track.track_step``
``camera_motion``, and the follow loop's hook (``docs/results/follow.md``,
"Ego-motion compensation").
"""

from __future__ import annotations

import numpy as np

from pfmf.errors import InputError


def rotation_homography(K, R_world_prev, R_world_cur) -> np.ndarray:
    """(3, 3) homography taking pixel coordinates of the previous frame to those of the
    current one for a camera that rotated from ``R_world_prev`` to ``R_world_cur`` ((3, 3)
    camera-to-world rotations, OpenCV axes; a (4, 4) pose is accepted too); ``K`` (3, 3)
    intrinsics, pixels."""
    K = np.asarray(K, np.float64)
    Rp = np.asarray(R_world_prev, np.float64)[:3, :3]
    Rc = np.asarray(R_world_cur, np.float64)[:3, :3]
    if K.shape != (3, 3):
        raise InputError(f"K must be (3, 3), got {K.shape}")
    H = K @ Rc.T @ Rp @ np.linalg.inv(K)
    return H / H[2, 2]


def check_homography(H) -> np.ndarray:
    """``H`` as a finite (3, 3) float64 array (InputError otherwise)."""
    a = np.asarray(H, dtype=np.float64)
    if a.shape != (3, 3) or not np.isfinite(a).all() or abs(a[2, 2]) < 1e-12:
        raise InputError(f"camera motion must be a finite (3, 3) homography with H[2, 2] != 0, "
                         f"got shape {a.shape}")
    return a


def apply_homography(H, xy, *, offset: float = 0.0) -> np.ndarray:
    """(N, 2) points ``xy`` (pixels) mapped by homography ``H``. ``offset`` is added to the
    points' coordinates to bring them to ``H``'s convention before, and taken off after
    (0.5 for coordinates in which pixel (i, j) covers [i, i + 1), as the tracker's
    particles and boxes; ``H`` from ``rotation_homography`` has pixel centres at
    integers). A point mapped behind the camera keeps its position."""
    H = check_homography(H)
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2) - offset
    q = p @ H[:2, :2].T + H[:2, 2]
    w = p @ H[2, :2] + H[2, 2]
    ok = w > 1e-9
    out = p.copy()
    out[ok] = q[ok] / w[ok, None]
    return out + offset
