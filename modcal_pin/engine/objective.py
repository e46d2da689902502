"""The weighted, optionally robust, least-squares objective of an identification.

Residuals are divided by their standard deviations: per row and axis for positions (the data's
own sigmas when given, else ``noise_m``), ``noise_rad`` for rotations. A robust loss acts on the
norm ``e`` of each row's weighted residual, with the scale ``c = loss_scale * s`` where ``s`` is a
robust (median absolute deviation) estimate of the weighted residuals' spread at the current
linearisation point, so it needs no exact noise level:

* huber: ``e^2`` inside ``c``, ``2 c e - c^2`` outside;
* soft_l1: ``2 c^2 (sqrt(1 + e^2 / c^2) - 1)``;
* cauchy: ``c^2 log(1 + e^2 / c^2)`` (redescending: gross outliers lose all influence).

Each iteration is solved as iteratively reweighted least squares with the weights of the current
point.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .equations import BlockMemory, Equations, Weighting
from .reduction import RotationRows

LOSSES = ("linear", "huber", "soft_l1", "cauchy")
MAD_TO_SIGMA = 1.4826  # median absolute deviation of a unit normal -> its standard deviation


def residual_weights(
    positions_sigma: np.ndarray | None, n_rows: int, k: int, noise_m: float, noise_rad: float
) -> np.ndarray:
    """Weights 1/sigma (N, k) of the residual components: position axes first, then rotation
    axes."""
    w = np.empty((n_rows, k))
    w[:, :3] = 1.0 / noise_m if positions_sigma is None else 1.0 / positions_sigma
    if k == 6:
        w[:, 3:] = 1.0 / noise_rad
    return w


def _median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D array by partition, without np.median's NaN check, which imports
    ``numpy.ma`` on first use in numpy 2 (15-40 ms of a fresh process's first fit)."""
    half = values.size // 2
    if values.size % 2:
        return float(np.partition(values, half)[half])
    if not values.size:
        return float(np.median(values))
    part = np.partition(values, [half - 1, half])
    return float((part[half - 1] + part[half]) / 2)


def robust_spread(weighted: np.ndarray) -> float:
    """Robust standard deviation of weighted residual components (N, k), never zero."""
    spread = MAD_TO_SIGMA * _median(np.abs(weighted).ravel())
    return spread if spread > 0 else max(float(np.sqrt(np.mean(weighted**2))), 1e-300)


class Objective:
    """Weighted residual vector and Jacobian in the solver's scaled parameter metric.

    ``weights`` (N, k): 1/sigma per residual component; ``scale`` (n,): parameter scaling
    (one ``length_unit_m`` of translation weighs as one radian).
    """

    def __init__(self, weights: np.ndarray, loss: str, loss_scale: float, scale: np.ndarray):
        self.w, self.loss, self.loss_scale, self.scale = weights, loss, loss_scale, scale
        self.c = loss_scale

    def set_scale_from(self, residuals: np.ndarray) -> None:
        """Fix the robust loss scale from the residuals (N, k) at the current point (no-op when
        linear)."""
        if self.loss != "linear":
            self.c = self.loss_scale * robust_spread(residuals * self.w)

    def _norms(self, r: np.ndarray) -> np.ndarray:
        return np.linalg.norm(r * self.w, axis=1)

    def robust_weights(self, r: np.ndarray) -> np.ndarray:
        if self.loss == "linear":
            return np.ones(len(r))
        e, c = self._norms(r), self.c
        if self.loss == "huber":
            return np.where(e <= c, 1.0, c / np.maximum(e, 1e-300))
        if self.loss == "soft_l1":
            return 1.0 / np.sqrt(1.0 + (e / c) ** 2)
        return 1.0 / (1.0 + (e / c) ** 2)  # cauchy

    def cost(self, r: np.ndarray) -> float:
        if self.loss == "linear":
            weighted = (r * self.w).ravel()
            return float(weighted @ weighted)
        e2 = np.sum((r * self.w) ** 2, axis=1)
        c = self.c
        if self.loss == "huber":
            e = np.sqrt(e2)
            return float(np.sum(np.where(e <= c, e2, 2 * c * e - c * c)))
        if self.loss == "soft_l1":
            return float(np.sum(2 * c * c * (np.sqrt(1 + e2 / (c * c)) - 1)))
        return float(np.sum(c * c * np.log1p(e2 / (c * c))))  # cauchy

    def equations(
        self,
        residuals: np.ndarray,
        jacobian_rows: Callable[[slice, np.ndarray], object],
        rows_of_blocks: list[slice] | None = None,
        rotation: RotationRows | None = None,
        memory: BlockMemory | None = None,
    ) -> Equations:
        """The weighted equations of the linearisation ``residuals`` (N, k), ``jacobian_rows``
        (:class:`~modcal_pin.engine.equations.Equations`, their blocks kept in ``memory``);
        ``rotation``: pose rows given by their translation rows (:meth:`rotation_rows`)."""
        c = 3 if rotation is not None else residuals.shape[1]  # the Jacobian's rows made
        weights = self.w[:, :c]
        if self.loss != "linear":
            weights = weights * np.sqrt(self.robust_weights(residuals))[:, None]
        weighting = Weighting.of(weights, self.scale)
        return Equations(residuals, jacobian_rows, weighting, rotation, rows_of_blocks, memory)

    def rotation_rows(self, psi: np.ndarray) -> RotationRows | None:
        """Pose rows by their translation rows, the rotation rows being ``J_t psi`` (psi (n, n)
        in SI), when every row has one weight for its translation axes and one for its rotation
        axes, in one ratio for all rows; else None."""
        w = self.w
        if w.shape[1] != 6 or not np.all(w[:, :3] == w[:, :1]) or not np.all(w[:, 3:] == w[:, 3:4]):
            return None
        ratio = w[:, 3] / w[:, 0]
        if not (np.all(ratio == ratio[0]) and np.isfinite(ratio[0]) and ratio[0] > 0):
            return None
        return RotationRows(psi * (self.scale[None, :] / self.scale[:, None]), float(ratio[0] ** 2))

    @property
    def equation_count(self) -> int:
        """The equations: the weighted residual components (one weighted zero is none)."""
        return int(np.count_nonzero(self.w))
