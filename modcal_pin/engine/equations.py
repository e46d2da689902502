"""The weighted equations of one linearisation, ``[A | y]^T`` a block of rows at a time: what
:mod:`modcal_pin.engine.reduction` reduces.

A block (:data:`~modcal_pin.engine.reduction.Blocks`) holds, per row of data, the Jacobian's first
``c`` residual components (all k, or the translation rows of pose data whose rotation rows follow
from them, :class:`~modcal_pin.engine.reduction.RotationRows`) and the residuals, each multiplied
by its weight (1/sigma, robust weight included) and the Jacobian's columns by the parameter scale.
When one weight holds for every equation it is left out of the blocks and taken on the reduced
factor instead. Blocks are kept, up to :data:`KEEP_BYTES`, for a second pass and for what is
asked of the same point afterwards (the translation rows, :meth:`Equations.translation_rows`),
in memory a :class:`BlockMemory` lends: the linearisations of one fit, one after the other,
write into the same pages (memory mapped afresh costs a page fault per 4 KiB touched, about as
much as making the Jacobian; one array of 4 MiB or more gets huge pages from numpy).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from ..robot.kinematics import BLOCK_ROWS, row_blocks
from .reduction import Reduced, RotationRows, reduce_blocks

KEEP_BYTES = 2**29  # weighted Jacobian blocks kept, at most (else evaluated again)

Block = np.ndarray | tuple[np.ndarray, np.ndarray]


class BlockMemory:
    """The memory of one linearisation's kept blocks at a time, lent again to the next: what a
    fit's later iterations write their blocks into. Blocks lent before :meth:`lend` is called
    again are overwritten: a caller holds one linearisation's blocks at a time."""

    def __init__(self) -> None:
        self._flat = np.zeros(0)
        self._clean = True  # zeros, as allocated

    def lend(self, size: int) -> np.ndarray:
        """``size`` float64 values, zero (a flat array, valid until the next call)."""
        if size > self._flat.size:
            self._flat, self._clean = np.zeros(size), True
        flat = self._flat[:size]
        if not self._clean:
            flat.fill(0.0)
        self._clean = False
        return flat


@dataclass(frozen=True, eq=False, repr=False)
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
    the slices of rows a block holds (default: :data:`BLOCK_ROWS` at a time); ``memory``: where
    the kept blocks are written (default: memory of their own)."""

    def __init__(
        self,
        residuals: np.ndarray,
        jacobian_rows: Callable[[slice, np.ndarray], object],
        weighting: Weighting,
        rotation: RotationRows | None = None,
        rows_of_blocks: list[slice] | None = None,
        memory: BlockMemory | None = None,
    ):
        self.residuals, self.jacobian_rows, self.weighting = residuals, jacobian_rows, weighting
        self.rotation = rotation
        self.n, self.c = len(weighting.scale), weighting.rows.shape[1]
        self.slices = rows_of_blocks or row_blocks(len(residuals), BLOCK_ROWS)
        self.kept: list[Block] = []
        self._height = self.n + residuals.shape[1] // self.c  # a block's rows: A's, then y's
        # the leading blocks kept: where each starts in the memory lent (float64 values)
        sizes = [self._height * self.c * (rows.stop - rows.start) for rows in self.slices]
        ends = np.cumsum(sizes, dtype=np.int64) if sizes else np.zeros(0, np.int64)
        self._starts = [int(e - s) for e, s in zip(ends, sizes) if e * 8 <= KEEP_BYTES]
        size = int(ends[len(self._starts) - 1]) if self._starts else 0
        self._memory = (memory or BlockMemory()).lend(size) if size else np.zeros(0)

    def __call__(self) -> Iterator[Block]:
        for i, rows in enumerate(self.slices):
            if i < len(self.kept):
                yield self.kept[i]
                continue
            keep = i == len(self.kept) and i < len(self._starts)
            out = self._block(rows, self._starts[i] if keep else None)
            if keep:
                self.kept.append(out)
            yield out

    def reduced(self, m: int, negligible: float, most: int | None = None) -> Reduced:
        """The ``m`` equations, of rank ``most`` at most when known, reduced
        (:func:`~modcal_pin.engine.reduction.reduce_blocks`)."""
        reduced = reduce_blocks(self, self.n, m, negligible, self.rotation, most)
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

    def _block(self, rows: slice, start: int | None) -> Block:
        """The block of ``rows``, written into the memory lent from ``start`` (None: its own)."""
        n, c, k = self.n, self.c, self.residuals.shape[1]
        shape = (self._height, c, rows.stop - rows.start)
        size = shape[0] * shape[1] * shape[2]
        out = np.zeros(shape) if start is None else self._memory[start : start + size]
        out = out.reshape(shape)
        self.jacobian_rows(rows, out[:n])
        weighting = self.weighting
        w = 1.0 if weighting.common is not None else weighting.rows[rows].T  # (c, len)
        if weighting.common is None:
            out[:n] *= w if np.all(weighting.scale == 1.0) else w * weighting.scale[:, None, None]
        out[n] = self.residuals[rows, :c].T * w
        if c < k:  # the rotation residuals, weighted as the translations (the ratio aside)
            out[n + 1] = self.residuals[rows, c:].T * w
        seen = _seen_columns(out[:n])
        if 2 * len(seen) < n:  # [A_c | y]^T, the rows component by component
            return seen, out[np.r_[seen, n : len(out)]].reshape(len(seen) + len(out) - n, -1)
        return out.reshape(len(out), -1)


def _seen_columns(J: np.ndarray) -> np.ndarray:
    """The columns of a block's Jacobian (n, c, len) that are not zero: those that are at the
    block's first row, and of the others those that are elsewhere (one look at the whole block
    only for the columns its first row does not show)."""
    first = np.any(J[:, :, 0] != 0.0, axis=1) if J.shape[2] else np.zeros(len(J), bool)
    rest = np.flatnonzero(~first)
    if rest.size:
        first[rest] = np.any(J[rest] != 0.0, axis=(1, 2))
    return np.flatnonzero(first)
