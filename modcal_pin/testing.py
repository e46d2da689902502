"""Assertions for transforms, with separate metre and radian tolerances (for tests, ours and
yours)."""

from __future__ import annotations

import numpy as np

from .robot.spatial import rotation_angle


def se3_distance(T_a: np.ndarray, T_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position distance [m] and rotation angle [rad] between transforms (..., 4, 4)."""
    T_a, T_b = np.asarray(T_a, dtype=float), np.asarray(T_b, dtype=float)
    dist = np.linalg.norm(T_a[..., :3, 3] - T_b[..., :3, 3], axis=-1)
    angle = rotation_angle(np.swapaxes(T_a[..., :3, :3], -1, -2) @ T_b[..., :3, :3])
    return dist, angle


def assert_se3_close(
    T_a: np.ndarray, T_b: np.ndarray, atol_m: float = 1e-9, atol_rad: float = 1e-9, msg: str = ""
) -> None:
    """Raise AssertionError unless every pair of transforms agrees within ``atol_m`` and
    ``atol_rad``."""
    dist, angle = se3_distance(T_a, T_b)
    worst_m, worst_rad = float(np.max(dist)), float(np.max(angle))
    if worst_m > atol_m or worst_rad > atol_rad:
        raise AssertionError(
            f"{msg + ': ' if msg else ''}transforms differ by {worst_m:.3e} m (tolerance "
            f"{atol_m:.1e}) and {worst_rad:.3e} rad (tolerance {atol_rad:.1e})"
        )
