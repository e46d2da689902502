"""The weighted equations of one linearisation, ``[A | y]^T`` a block of rows at a time: what
:mod:`modcal_pin.engine.reduction` reduces.

A block (:data:`~modcal_pin.engine.reduction.Blocks`) holds, per row of data, the Jacobian's first
``c`` residual components (all k, or the translation rows of pose data whose rotation rows follow
from them, :class:`~modcal_pin.engine.reduction.RotationRows`) and the residuals, each multiplied
by its weight (1/sigma, robust weight included) and the Jacobian's columns by the parameter scale.
When one weight holds for every equation it is left out of the blocks and taken on the reduced
factor instead. Blocks are kept, up to :data:`KEEP_BYTES`, for a second pass and for what is
asked of the same point afterwards (the translation rows, :meth:`Equations.translation_rows`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from ..robot.kinematics import BLOCK_ROWS, row_blocks
from .reduction import Reduced, RotationRows, reduce_blocks

KEEP_BYTES = 2**29  # weighted Jacobian blocks kept, at most (else evaluated again)

Block = np.ndarray | tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True, eq=False)
class Weighting:
    """The weights of the equations: ``rows`` (N, c) per row and residual component (robust
    weights included), the parameter ``scale`` (n,), and ``common``, the one weight of every
    equation when there is one (unit scale; then not applied to the blocks)."""

    rows: np.ndarray
    scale: np.ndarray
    common: float | None

    @classmethod
    def of(cls, rows: np.ndarray, scale: np.ndarray) -> Weighting:
        common = float(rows.flat[0]) if rows.size and np.all(scale == 1.0) else None
        return cls(rows, scale, common if common is not None and np.all(rows == common) else None)


class Equations:
    """The blocks of one linearisation's weighted equations (callable: a fresh pass over them).

    ``residuals`` (N, k); ``jacobian_rows(rows, out)`` writes the Jacobian of a slice of the rows
    into the zeros ``out`` (n, c, len); ``rotation``: pose rows given by their translation rows
    (then c = 3 and a block adds the rotation residuals as a row of its own); ``rows_of_blocks``:
    the slices of rows a block holds (default: :data:`BLOCK_ROWS` at a time)."""

    def __init__(
        self,
        residuals: np.ndarray,
        jacobian_rows: Callable[[slice, np.ndarray], object],
        weighting: Weighting,
        rotation: RotationRows | None = None,
        rows_of_blocks: list[slice] | None = None,
    ):
        self.residuals, self.jacobian_rows, self.weighting = residuals, jacobian_rows, weighting
        self.rotation = rotation
        self.n, self.c = len(weighting.scale), weighting.rows.shape[1]
        self.slices = rows_of_blocks or row_blocks(len(residuals), BLOCK_ROWS)
        self.kept: list[Block] = []

    def __call__(self) -> Iterator[Block]:
        for i, rows in enumerate(self.slices):
            if i < len(self.kept):
                yield self.kept[i]
                continue
            out = self._block(rows)
            size = out[1].nbytes if isinstance(out, tuple) else out.nbytes
            if i == len(self.kept) and (i + 1) * size <= KEEP_BYTES:
                self.kept.append(out)
            yield out

    def reduced(self, m: int, negligible: float) -> Reduced:
        """The ``m`` equations reduced (:func:`~modcal_pin.engine.reduction.reduce_blocks`)."""
        reduced = reduce_blocks(self, self.n, m, negligible, self.rotation)
        common = self.weighting.common
        if common is None:
            return reduced
        return Reduced(reduced.R * common, reduced.z * common, reduced.rest * common**2, reduced.m)

    def translation_rows(self) -> list[tuple[slice, np.ndarray]] | None:
        """The Jacobian's translation rows, unweighted, of every block as (rows, J (len, 3, n)),
        when the blocks were all kept and hold them; else None."""
        weighting, n = self.weighting, self.n
        if self.c != 3 or len(self.kept) < len(self.slices) or not np.all(weighting.rows > 0):
            return None
        out = []
        for rows, block in zip(self.slices, self.kept):
            if isinstance(block, tuple):
                columns, data = block
                J = np.zeros((n, 3, rows.stop - rows.start))
                J[columns] = data[: len(columns)].reshape(len(columns), 3, -1)
            else:
                J = block[:n].reshape(n, 3, -1)  # a view: unweighted with a common weight
            if weighting.common is None:  # (the blocks leave a common weight out)
                J = J / weighting.rows[rows].T
                if np.any(weighting.scale != 1.0):
                    J /= weighting.scale[:, None, None]
            out.append((rows, J.transpose(2, 1, 0)))
        return out

    def _block(self, rows: slice) -> Block:
        n, c, k = self.n, self.c, self.residuals.shape[1]
        out = np.zeros((n + k // c, c, rows.stop - rows.start))
        self.jacobian_rows(rows, out[:n])
        weighting = self.weighting
        w = 1.0 if weighting.common is not None else weighting.rows[rows].T  # (c, len)
        if weighting.common is None:
            out[:n] *= w if np.all(weighting.scale == 1.0) else w * weighting.scale[:, None, None]
        out[n] = self.residuals[rows, :c].T * w
        if c < k:  # the rotation residuals, weighted as the translations (the ratio aside)
            out[n + 1] = self.residuals[rows, c:].T * w
        seen = np.flatnonzero(np.any(out[:n] != 0.0, axis=(1, 2)))
        if 2 * len(seen) < n:  # [A_c | y]^T, the rows component by component
            return seen, out[np.r_[seen, n : len(out)]].reshape(len(seen) + len(out) - n, -1)
        return out.reshape(len(out), -1)
