"""A weighted linear least-squares problem reduced to its n x n triangular factor, a block of
equations at a time.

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
  The second pass is skipped when the rank of the equations is known to be at most the number of
  directions the Gram matrix resolves (``most``: a structural rank): the rest are then null.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np

QR_EQUATIONS = 2304  # 384 full poses
RESOLVED = 1e-3


@dataclass(frozen=True, eq=False, repr=False)
class Reduced:
    """A weighted least-squares problem ``min |y - A x|`` (m equations) as ``R`` (n, n) upper
    triangular and ``z = Q^T y`` (n,) with ``rest = |y|^2 - |z|^2``:
    ``|y - A x|^2 = |z - R x|^2 + rest``."""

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
# sees its own instances): (len(columns) + 1, equations). With :class:`RotationRows` a block holds
# the translation rows, ``[A_t | y_t | y_r]^T`` (n + 2, 3 per pose), or (columns, the same of them).
Blocks = Callable[[], Iterable["np.ndarray | tuple[np.ndarray, np.ndarray]"]]


@dataclass(frozen=True, eq=False, repr=False)
class RotationRows:
    """Pose equations given by their translation rows: each pose's rotation rows are
    ``A_r = A_t psi`` (``psi`` (n, n), fixed; for the local-POE Jacobian's columns
    ``Ad = [[R, hat(p) R], [0, R]]`` a rotation column's rotation rows are its block's translation
    column's translation rows), weighted ``ratio`` times the translation rows (squared weights,
    the same for every pose)."""

    psi: np.ndarray
    ratio: float

    def gram(self, gram_t: np.ndarray) -> np.ndarray:
        """The Gram matrix (n + 1, n + 1) of ``[A | y]`` from that of the blocks (n + 2, n + 2)."""
        n, psi, rho = len(self.psi), self.psi, self.ratio
        out = np.empty((n + 1, n + 1))
        out[:n, :n] = gram_t[:n, :n] + rho * (psi.T @ gram_t[:n, :n] @ psi)
        out[:n, n] = out[n, :n] = gram_t[:n, n] + rho * (psi.T @ gram_t[:n, n + 1])
        out[n, n] = gram_t[n, n] + rho * gram_t[n + 1, n + 1]
        return out

    def equations(self, data: np.ndarray) -> np.ndarray:
        """A block (n + 2, 3 per pose) as ``[A | y]^T`` of all its rows (n + 1, 6 per pose)."""
        n = len(self.psi)
        rotation = np.vstack([self.psi.T @ data[:n], data[n + 1 :]]) * np.sqrt(self.ratio)
        return np.hstack([data[: n + 1], rotation])


def _parts(
    block: np.ndarray | tuple[np.ndarray, np.ndarray], n: int, rotation: RotationRows | None
) -> tuple[np.ndarray, np.ndarray]:
    """(the block's rows among those of its full form, n + 1 or n + 2; its data)."""
    width = n + (1 if rotation is None else 2)
    if isinstance(block, tuple):
        columns, data = block
        return np.concatenate([columns, np.arange(n, width)]), data
    return np.arange(width), block


def reduce_blocks(
    blocks: Blocks,
    n: int,
    m: int,
    negligible: float = 0.0,
    rotation: RotationRows | None = None,
    most: int | None = None,
) -> Reduced:
    """The problem of ``m`` equations given by ``blocks``, by the normal equations where they are as
    good as QR for a rank threshold ``negligible`` (relative to the largest singular value; 0: QR),
    and where there are more equations than one QR step takes; ``rotation``: the blocks hold pose
    equations' translation rows; ``most``: an upper bound on the equations' rank, when known."""
    reduced = (
        _by_normal_equations(blocks, n, m, negligible, rotation, most)
        if negligible > 0 and m > QR_EQUATIONS
        else None
    )
    return reduced if reduced is not None else _by_qr(blocks, n, m, rotation)


def _full_blocks(
    blocks: Blocks, n: int, rotation: RotationRows | None
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Each block as (its rows among the n + 1 of ``[A | y]^T``, its ``[A | y]^T`` rows)."""
    for block in blocks():
        rows, data = _parts(block, n, rotation)
        if rotation is not None:
            full = np.zeros((n + 2, data.shape[1]))
            full[rows] = data
            rows, data = np.arange(n + 1), rotation.equations(full)
        yield rows, data


def _by_qr(blocks: Blocks, n: int, m: int, rotation: RotationRows | None = None) -> Reduced:
    factor, waiting = np.zeros((0, n + 1)), 0
    pending: list[np.ndarray] = []
    for rows, data in _full_blocks(blocks, n, rotation):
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


def _by_normal_equations(
    blocks: Blocks,
    n: int,
    m: int,
    negligible: float,
    rotation: RotationRows | None = None,
    most: int | None = None,
) -> Reduced | None:
    """The reduction from the Gram matrix, or None where it could decide otherwise than QR
    (``most``: the equations' rank at most, when known)."""
    width = n + (1 if rotation is None else 2)
    gram = np.zeros((width, width))
    for block in blocks():
        rows, data = _parts(block, n, rotation)
        gram[np.ix_(rows, rows)] += data @ data.T
    if rotation is not None:
        gram = rotation.gram(gram)
    lam, V = np.linalg.eigh(gram[:n, :n])
    if not lam[-1] > 0:
        return None
    small = lam < RESOLVED**2 * lam[-1]
    r = int(np.count_nonzero(~small))
    if small.any() and r != most and _weighty(blocks, (n, rotation), V[:, small], gram, negligible):
        return None
    root = np.sqrt(lam[~small])
    Q, R = np.linalg.qr(np.vstack([root[:, None] * V[:, ~small].T, np.zeros((n - r, n))]))
    z0 = (V[:, ~small].T @ gram[:n, n]) / root
    z = Q.T @ np.concatenate([z0, np.zeros(n - r)])
    return Reduced(R, z, max(float(gram[n, n] - z0 @ z0), 0.0), m)


def _weighty(
    blocks: Blocks,
    shape: tuple[int, RotationRows | None],
    directions: np.ndarray,
    gram: np.ndarray,
    negligible: float,
) -> bool:
    """Whether the equations see the ``directions`` (n, s) the Gram matrix calls small, in a second
    pass over the blocks: ``|A V|`` above a tenth of ``negligible`` times A's smallest column
    norm (below any rank threshold of ``negligible``)."""
    n, rotation = shape
    norms = np.sqrt(np.diag(gram)[:n])
    limit2 = (0.1 * negligible * norms[norms > 0].min()) ** 2
    s = directions.shape[1]
    if rotation is not None:  # the rotation rows' A_r V = A_t (psi V)
        directions = np.hstack([directions, rotation.psi @ directions])
    weights = np.ones(directions.shape[1])
    if rotation is not None:
        weights[s:] = rotation.ratio
    mass = 0.0
    for block in blocks():
        rows, data = _parts(block, n, rotation)
        C = directions[rows[rows < n]].T @ data[: np.count_nonzero(rows < n)]
        mass += float(np.einsum("ij,ij->i", C, C) @ weights)
        if mass > limit2:
            return True
    return False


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
