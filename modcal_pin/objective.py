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

from dataclasses import dataclass

import numpy as np

LOSSES = ("linear", "huber", "soft_l1", "cauchy")
MAD_TO_SIGMA = 1.4826   # median absolute deviation of a unit normal -> its standard deviation


def residual_weights(positions_sigma: np.ndarray | None, n_rows: int, k: int, noise_m: float,
                     noise_rad: float) -> np.ndarray:
    """Weights 1/sigma (N, k) of the residual components: position axes first, then rotation axes."""
    w = np.empty((n_rows, k))
    w[:, :3] = 1.0 / noise_m if positions_sigma is None else 1.0 / positions_sigma
    if k == 6:
        w[:, 3:] = 1.0 / noise_rad
    return w


def robust_spread(weighted: np.ndarray) -> float:
    """Robust standard deviation of weighted residual components (N, k), never zero."""
    spread = MAD_TO_SIGMA * float(np.median(np.abs(weighted)))
    return spread if spread > 0 else max(float(np.sqrt(np.mean(weighted ** 2))), 1e-300)


@dataclass(frozen=True, eq=False)
class Reduced:
    """A weighted least-squares problem ``min |y - A x|`` (m equations) as ``R`` (n, n) upper
    triangular and ``z = Q^T y`` (n,) with ``rest = |y|^2 - |z|^2``: ``|y - A x|^2 = |z - R x|^2 + rest``."""

    R: np.ndarray
    z: np.ndarray
    rest: float
    m: int

    @property
    def residual_norm2(self) -> float:
        """|y|^2, the weighted squared residual at the linearisation point."""
        return float(self.z @ self.z) + self.rest

    def finite(self) -> bool:
        return bool(np.all(np.isfinite(self.R)) and np.all(np.isfinite(self.z)) and np.isfinite(self.rest))


class Objective:
    """Weighted residual vector and Jacobian in the solver's scaled parameter metric.

    ``weights`` (N, k): 1/sigma per residual component; ``scale`` (n,): parameter scaling
    (one ``length_unit_m`` of translation weighs as one radian).
    """

    def __init__(self, weights: np.ndarray, loss: str, loss_scale: float, scale: np.ndarray):
        self.w, self.loss, self.loss_scale, self.scale = weights, loss, loss_scale, scale
        self.c = loss_scale

    def set_scale_from(self, residuals: np.ndarray) -> None:
        """Fix the robust loss scale from the residuals (N, k) at the current point (no-op when linear)."""
        if self.loss != "linear":
            self.c = self.loss_scale * robust_spread(residuals * self.w)

    def _norms(self, r: np.ndarray) -> np.ndarray:
        return np.linalg.norm(r * self.w, axis=1)

    def robust_weights(self, r: np.ndarray) -> np.ndarray:
        e, c = self._norms(r), self.c
        if self.loss == "huber":
            return np.where(e <= c, 1.0, c / np.maximum(e, 1e-300))
        if self.loss == "soft_l1":
            return 1.0 / np.sqrt(1.0 + (e / c) ** 2)
        if self.loss == "cauchy":
            return 1.0 / (1.0 + (e / c) ** 2)
        return np.ones_like(e)

    def cost(self, r: np.ndarray) -> float:
        e2 = np.sum((r * self.w) ** 2, axis=1)
        c = self.c
        if self.loss == "huber":
            e = np.sqrt(e2)
            return float(np.sum(np.where(e <= c, e2, 2 * c * e - c * c)))
        if self.loss == "soft_l1":
            return float(np.sum(2 * c * c * (np.sqrt(1 + e2 / (c * c)) - 1)))
        if self.loss == "cauchy":
            return float(np.sum(c * c * np.log1p(e2 / (c * c))))
        return float(np.sum(e2))

    def reduced(self, residuals: np.ndarray, jacobian: np.ndarray, chunk_rows: int = 384) -> Reduced:
        """The weighted least-squares problem ``min |y - A x|`` reduced by a QR factorisation of
        ``[A | y]``, ``chunk_rows`` measurement rows at a time: memory stays linear in the rows (no
        m x m matrix), and blocks of a few thousand equations keep LAPACK in cache (twice as fast as
        blocks of 25,000)."""
        N, k, n = jacobian.shape
        root = np.sqrt(self.robust_weights(residuals))[:, None]
        factor = np.zeros((0, n + 1))
        for start in range(0, N, chunk_rows):
            rows = slice(start, min(start + chunk_rows, N))
            w = self.w[rows] * root[rows]
            block = np.empty((w.shape[0], k, n + 1))
            np.multiply(jacobian[rows], (w[:, :, None] * self.scale[None, None, :]), out=block[:, :, :n])
            block[:, :, n] = residuals[rows] * w
            factor = np.asarray(np.linalg.qr(np.vstack([factor, block.reshape(-1, n + 1)]), mode="r"))
        if factor.shape[0] < n + 1:
            factor = np.vstack([factor, np.zeros((n + 1 - factor.shape[0], n + 1))])
        return Reduced(factor[:n, :n], factor[:n, n], float(factor[n, n] ** 2), N * k)
