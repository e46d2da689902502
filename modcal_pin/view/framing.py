"""Framing the view: the camera that shows every point, the floor grid, round factors.

meshcat's orbit camera looks at the world origin, so the scene is drawn shifted to put the target
computed here at the origin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..robot.model import KinematicModel
from ..robot.structure import FRAME_KINDS

if TYPE_CHECKING:
    from .geometry import Part

FOV_DEG = 40.0
VIEW_DIRECTION = np.array([1.0, -1.3, 0.8]) / np.linalg.norm([1.0, -1.3, 0.8])  # camera side


def floor_height(
    parts: Sequence[Part], poses: Sequence[np.ndarray], model: KinematicModel
) -> float:
    """Where the robot stands: the bottom of its root link's visuals (z = 0 without any)."""
    s = model.structure
    bottoms = [
        float(np.min((T[:3, :3] @ p.corners.T)[2] + T[2, 3]))
        for p, T in zip(parts, poses)
        if s.frame_parent_joint[s.frame(p.frame[0], FRAME_KINDS[p.frame[1]])] == 0
    ]
    return min(bottoms) if bottoms else 0.0


def nice_floor(x: float) -> float:
    """The largest of 1, 2, 5 times a power of ten that is <= x (x > 0)."""
    power = 10.0 ** math.floor(math.log10(x))
    return max(m * power for m in (1.0, 2.0, 5.0) if m * power <= x * (1 + 1e-12))


def half_diagonal(points: np.ndarray) -> float:
    return float(np.linalg.norm(points.max(0) - points.min(0))) / 2 or 0.5


def grid_spacing(points: np.ndarray) -> float:
    """The floor grid's square [m]: 1, 2 or 5 x 10^k, about a tenth of the scene's width."""
    lo, hi = points.min(0)[:2], points.max(0)[:2]
    return nice_floor(max(float(np.max(hi - lo)), 1e-3) / 10)


def floor_grid(points: np.ndarray, z: float) -> np.ndarray:
    """Line segments (2 n, 3) of a floor grid at height ``z`` under the scene, a nice spacing, ~10
    cells across.

    meshcat's own 20 m grid is hidden: headless Chromium (SwiftShader) drops every line that crosses
    the camera's near plane, which leaves only its far half.
    """
    lo, hi = points.min(0)[:2], points.max(0)[:2]
    spacing = grid_spacing(points)
    lo, hi = np.floor(lo / spacing - 1) * spacing, np.ceil(hi / spacing + 1) * spacing
    xs, ys = (
        np.arange(lo[0], hi[0] + spacing / 2, spacing),
        np.arange(lo[1], hi[1] + spacing / 2, spacing),
    )
    lines = [((x, lo[1], z), (x, hi[1], z)) for x in xs] + [
        ((lo[0], y, z), (hi[0], y, z)) for y in ys
    ]
    return np.array(lines, dtype=float).reshape(-1, 3)


def frame_camera(points: np.ndarray, aspect: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Target, camera offset from it (world) and distance: all ``points`` in view, their picture
    centred."""
    d = VIEW_DIRECTION
    right = np.cross([0.0, 0.0, 1.0], d)
    right /= np.linalg.norm(right)
    up = np.cross(d, right)
    tan_v = math.tan(math.radians(FOV_DEG) / 2)
    tans = np.array([tan_v * aspect, tan_v])
    centre = (points.min(0) + points.max(0)) / 2
    for _ in range(3):  # distance to fit, then move the target to the middle of the picture, again
        q = points - centre
        xy, z = np.c_[q @ right, q @ up], q @ d
        distance = max(
            float(np.max(z + np.max(np.abs(xy) / tans, axis=1))) * 1.08,
            float(np.max(np.abs(z))) * 1.5,
            0.05,
        )
        picture = xy / (distance - z)[:, None]
        middle = (picture.min(0) + picture.max(0)) / 2 * distance
        centre = centre + middle[0] * right + middle[1] * up
    return centre, d * distance, distance
