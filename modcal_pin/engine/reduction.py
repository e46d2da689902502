"""A weighted linear least-squares problem reduced to its n x n triangular factor, a block of equations at a time.

``min |y - A x|`` (m equations, n parameters) becomes ``R`` (n, n), ``z`` (n,) and ``rest`` with
``|y - A x|^2 = |z - R x|^2 + rest``; neither an m x m matrix nor the whole of ``A`` is ever held.
The equations come as blocks ``[A | y]^T`` (n + 1, equations of the block), two ways:

* QR of ``[A | y]``, :data:`QR_EQUATIONS` equations at a time (LAPACK stays in cache);
* the normal equations, ``gram = [A | y]^T [A | y]`` (one matrix product per block, a third of the
  time) and the eigen-decomposition of its n x n part. They square the condition number, so they
  are taken only where they decide what QR would: every direction whose singular value is below
  :data:`RESOLVED` of the largest is checked, in a second pass over the blocks, to be negligible
  (``|A V_small|`` under a tenth of ``negligible`` times the smallest column norm: below any rank
  threshold of ``negligible`` relative to the largest singular value); the other directions are
  resolved to about ``eps / RESOLVED^2 ~ 2e-10`` relative. Otherwise the blocks are factored by QR.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

QR_EQUATIONS = 2304  # 384 full poses
RESOLVED = 1e-3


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
        return bool(
            np.all(np.isfinite(self.R)) and np.all(np.isfinite(self.z)) and np.isfinite(self.rest)
        )


# a fresh pass over the blocks of equations: ``[A | y]^T`` (n + 1, equations), or (columns,
# ``[A_c | y]^T``) with only the columns of A that are not zero in the block (one assembly of a kit
# sees its own instances): (len(columns) + 1, equations)
Blocks = Callable[[], Iterable["np.ndarray | tuple[np.ndarray, np.ndarray]"]]


def _parts(
    block: np.ndarray | tuple[np.ndarray, np.ndarray], n: int
) -> tuple[np.ndarray, np.ndarray]:
    """(the block's rows among the n + 1 of ``[A | y]^T``, its data)."""
    if isinstance(block, tuple):
        columns, data = block
        return np.append(columns, n), data
    return np.arange(n + 1), block


def reduce_blocks(blocks: Blocks, n: int, m: int, negligible: float = 0.0) -> Reduced:
    """The problem of ``m`` equations given by ``blocks``, by the normal equations where they are as
    good as QR for a rank threshold ``negligible`` (relative to the largest singular value; 0: QR),
    and where there are more equations than one QR step takes."""
    reduced = (
        _by_normal_equations(blocks, n, m, negligible)
        if negligible > 0 and m > QR_EQUATIONS
        else None
    )
    return reduced if reduced is not None else _by_qr(blocks, n, m)


def _by_qr(blocks: Blocks, n: int, m: int) -> Reduced:
    factor, waiting = np.zeros((0, n + 1)), 0
    pending: list[np.ndarray] = []
    for block in blocks():
        rows, data = _parts(block, n)
        if len(rows) == n + 1:
            for start in range(0, data.shape[1], QR_EQUATIONS):
                part = data[:, start : start + QR_EQUATIONS].T
                factor = np.asarray(np.linalg.qr(np.vstack([factor, *pending, part]), mode="r"))
                pending, waiting = [], 0
            continue
        small = np.asarray(np.linalg.qr(data.T, mode="r"))  # the block's own columns first
        scattered = np.zeros((small.shape[0], n + 1))
        scattered[:, rows] = small
        pending.append(scattered)
        waiting += len(scattered)
        if waiting >= QR_EQUATIONS:
            factor = np.asarray(np.linalg.qr(np.vstack([factor, *pending]), mode="r"))
            pending, waiting = [], 0
    if pending:
        factor = np.asarray(np.linalg.qr(np.vstack([factor, *pending]), mode="r"))
    if factor.shape[0] < n + 1:
        factor = np.vstack([factor, np.zeros((n + 1 - factor.shape[0], n + 1))])
    return Reduced(factor[:n, :n], factor[:n, n], float(factor[n, n] ** 2), m)


def _by_normal_equations(blocks: Blocks, n: int, m: int, negligible: float) -> Reduced | None:
    """The reduction from the Gram matrix, or None where it could decide otherwise than QR."""
    gram = np.zeros((n + 1, n + 1))
    for block in blocks():
        rows, data = _parts(block, n)
        gram[np.ix_(rows, rows)] += data @ data.T
    lam, V = np.linalg.eigh(gram[:n, :n])
    if not lam[-1] > 0:
        return None
    small = lam < RESOLVED**2 * lam[-1]
    if small.any():
        norms = np.sqrt(np.diag(gram)[:n])
        limit2 = (0.1 * negligible * norms[norms > 0].min()) ** 2
        mass = 0.0
        for block in blocks():
            rows, data = _parts(block, n)
            C = V[rows[:-1]][:, small].T @ data[:-1]
            mass += float(np.sum(C * C))
            if mass > limit2:
                return None
    r = int(np.count_nonzero(~small))
    root = np.sqrt(lam[~small])
    Q, R = np.linalg.qr(np.vstack([root[:, None] * V[:, ~small].T, np.zeros((n - r, n))]))
    z0 = (V[:, ~small].T @ gram[:n, n]) / root
    z = Q.T @ np.concatenate([z0, np.zeros(n - r)])
    return Reduced(R, z, max(float(gram[n, n] - z0 @ z0), 0.0), m)


def stacked(problem: Reduced, A: np.ndarray, y: np.ndarray) -> Reduced:
    """``problem`` with the equations ``A x ~ y`` (rows, n) added below, reduced again to n x n."""
    n = problem.R.shape[0]
    factor = np.asarray(
        np.linalg.qr(
            np.vstack([np.column_stack([problem.R, problem.z]), np.column_stack([A, y])]), mode="r"
        )
    )
    if factor.shape[0] < n + 1:
        factor = np.vstack([factor, np.zeros((n + 1 - factor.shape[0], n + 1))])
    return Reduced(
        factor[:n, :n], factor[:n, n], problem.rest + float(factor[n, n] ** 2), problem.m + len(y)
    )
