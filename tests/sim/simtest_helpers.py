"""Helpers shared by the sim tests."""

import numpy as np


def project(K: np.ndarray, T_cam_world: np.ndarray, p_world) -> np.ndarray:
    """Pixel (u, v) of a world point in an OpenCV camera (hand pinhole projection)."""
    p = T_cam_world[:3, :3] @ np.asarray(p_world, float) + T_cam_world[:3, 3]
    return np.array([K[0, 0] * p[0] / p[2] + K[0, 2], K[1, 1] * p[1] / p[2] + K[1, 2]])
