"""What the view marks besides the robots: its colours, residual sizes against the noise, the scale
bar.

The colours are the Okabe-Ito palette (distinct for the common colour-vision deficiencies). A
residual is sorted by its length against a bound: :data:`NOISE_BOUND` times the per-axis noise
sigma (99 % of pure-noise residuals are shorter), or, without a noise figure, the RMS of the
residuals drawn.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

GHOST_RGB = (0.80, 0.475, 0.655)  # reddish purple: the calibrated robot
MEASURED_RGB = (0.0, 0.447, 0.698)  # blue
PREDICTED_RGB = (0.337, 0.706, 0.914)  # sky blue
HIGHLIGHT_RGB = (0.0, 0.0, 0.0)  # black: the residual of the row the robots are drawn at
SCALE_RGB = (0.0, 0.0, 0.0)
RESIDUAL_RGB = (
    (0.0, 0.620, 0.451),
    (0.902, 0.624, 0.0),
    (0.835, 0.369, 0.0),
)  # green, orange, vermillion
RESIDUAL_STEP = 3.0  # the second class ends at this many bounds
NOISE_BOUND = 3.368  # sqrt of the chi-square (3 dof) 0.99 quantile


def residual_bound(lengths: np.ndarray, noise_m: float | None) -> tuple[float, str]:
    """The first class's upper bound [m] and what it is: "noise" (NOISE_BOUND sigma) or "RMS"."""
    if noise_m:
        return NOISE_BOUND * float(noise_m), "noise"
    rms = float(np.sqrt(np.mean(lengths**2))) if lengths.size else 0.0
    return rms, "RMS"


def residual_classes(lengths: np.ndarray, bound_m: float) -> np.ndarray:
    """0 within the bound, 1 within :data:`RESIDUAL_STEP` bounds, 2 beyond, for each length [m]."""
    if bound_m <= 0:
        return np.zeros(lengths.shape, int)
    return (lengths > bound_m).astype(int) + (lengths > RESIDUAL_STEP * bound_m).astype(int)


def scale_bar(points: np.ndarray, spacing: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """The ends (3,), (3,) [m] of a bar one grid square long on the floor at ``z``, along x, centred
    in x under the scene and at its front edge (smallest y: the camera's side)."""
    centre_x = float((points[:, 0].min() + points[:, 0].max()) / 2)
    front_y = float(points[:, 1].min())
    return np.array([centre_x - spacing / 2, front_y, z]), np.array(
        [centre_x + spacing / 2, front_y, z]
    )


def css(rgb: Sequence[float]) -> str:
    """A colour as CSS ``#rrggbb``."""
    return "#" + "".join(f"{int(round(255 * float(c))):02x}" for c in rgb[:3])
