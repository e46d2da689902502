"""Transforms of many rows at once as component arrays, for forward kinematics over many
configurations.

:class:`Poses` holds N transforms as rotation blocks ``R`` (3, 3, N) and translations ``p`` (3, N)
[m]: each entry of every row is one contiguous array, so a product of two stacks is a few dozen
vector operations (numpy's stacked (N, 4, 4) products loop over rows of four numbers). The rotation
blocks may be the paper's first-order (not orthonormal) matrices; :meth:`Poses.inverse` says when it
needs them rigid. ``T_a_b`` conventions as in :mod:`modcal_pin.robot.spatial`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spatial import hat3

IDENTITY = np.eye(4)
BLOCK_ROWS = 2048  # rows worked on at a time: the arrays of a block stay in cache


def coordinate_axis(twist: np.ndarray) -> tuple[int | None, float]:
    """The coordinate axis (0, 1, 2) a unit rotation twist ``(0, w)`` turns about and its sense
    (+-1); (None, 0) for a translation or another axis."""
    w = twist[3:]
    axis = int(np.argmax(np.abs(w)))
    return (axis, 1.0 if w[axis] > 0 else -1.0) if abs(w[axis]) == 1.0 else (None, 0.0)


def row_blocks(n: int, size: int = BLOCK_ROWS) -> list[slice]:
    """Consecutive slices of at most ``size`` of ``n`` rows."""
    return [slice(start, min(start + size, n)) for start in range(0, n, size)]


@dataclass(frozen=True, eq=False, repr=False)
class Poses:
    """N transforms: ``R`` (3, 3, N), ``p`` (3, N); row n is ``[[R[:, :, n], p[:, n]], [0, 1]]``."""

    R: np.ndarray
    p: np.ndarray

    @classmethod
    def of(cls, T: np.ndarray) -> Poses:
        """From homogeneous transforms (N, 4, 4)."""
        T = np.asarray(T, dtype=float)
        return cls(
            np.ascontiguousarray(T[:, :3, :3].transpose(1, 2, 0)),
            np.ascontiguousarray(T[:, :3, 3].T),
        )

    @classmethod
    def constant(cls, M: np.ndarray, n: int) -> Poses:
        """One transform (4, 4) repeated on n rows."""
        M = np.asarray(M, dtype=float)
        return cls(np.repeat(M[:3, :3, None], n, axis=2), np.repeat(M[:3, 3, None], n, axis=1))

    def __len__(self) -> int:
        return self.p.shape[1]

    def homogeneous(self) -> np.ndarray:
        """The transforms as an (N, 4, 4) array."""
        out = np.zeros((len(self), 4, 4))
        out[:, :3, :3] = self.R.transpose(2, 0, 1)
        out[:, :3, 3] = self.p.T
        out[:, 3, 3] = 1.0
        return out

    def times(self, M: np.ndarray) -> Poses:
        """``T @ M`` for every row, M (4, 4) one transform."""
        M = np.asarray(M, dtype=float)
        if np.array_equal(M, IDENTITY):
            return self
        return Poses(np.matmul(M[:3, :3].T, self.R), np.matmul(M[:3, 3], self.R) + self.p)

    def before(self, M: np.ndarray) -> Poses:
        """``M @ T`` for every row, M (4, 4) one transform."""
        M = np.asarray(M, dtype=float)
        if np.array_equal(M, IDENTITY):
            return self
        R = np.tensordot(M[:3, :3], self.R, axes=1)
        return Poses(R, M[:3, :3] @ self.p + M[:3, 3, None])

    def compose(self, other: Poses) -> Poses:
        """``T_n @ U_n`` row by row."""
        R = np.einsum("ijn,jkn->ikn", self.R, other.R)
        return Poses(R, np.einsum("ijn,jn->in", self.R, other.p) + self.p)

    def inverse(self, rigid: bool = True) -> Poses:
        """Row-wise inverses: ``[[R^T, -R^T p], [0, 1]]`` when rigid, else by solving with R."""
        if rigid:
            Rt = np.ascontiguousarray(self.R.transpose(1, 0, 2))
        else:
            Rt = np.ascontiguousarray(np.linalg.inv(self.R.transpose(2, 0, 1)).transpose(1, 2, 0))
        return Poses(Rt, -np.einsum("ijn,jn->in", Rt, self.p))

    def rows(self, index: slice | np.ndarray) -> Poses:
        return Poses(self.R[:, :, index], self.p[:, index])

    def moved(
        self,
        twist: np.ndarray,
        amount: np.ndarray,
        trig: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> Poses:
        """``T_n Exp(twist * amount_n)`` for a pure rotation ``(0, w)`` (unit w) or pure translation
        ``(v, 0)`` twist: ``p + a R v``; about a coordinate axis, two columns of R turned; about any
        other axis, Rodrigues ``R + sin(a) R K + (1 - cos(a)) R K^2``. ``trig``: (sin, cos) of
        ``amount`` when known."""
        amount = np.asarray(amount, dtype=float)
        v, w = twist[:3], twist[3:]
        if not np.any(w):
            return Poses(self.R, self.p + amount * np.matmul(v, self.R))
        axis, sign = coordinate_axis(twist)
        sin, cos = trig if trig is not None else (np.sin(amount), np.cos(amount))
        if axis is not None:
            return self.turned(axis, sign * sin, cos)
        K = hat3(w)
        RK = np.matmul(K.T, self.R)
        return Poses(self.R + sin * RK + (1.0 - cos) * np.matmul(K.T, RK), self.p)

    def turned(self, axis: int, sin: np.ndarray, cos: np.ndarray) -> Poses:
        """``T_n Rot(axis, a_n)`` about coordinate ``axis`` (0, 1, 2) given ``sin`` and ``cos`` of
        the angles: the other two columns of R turned."""
        b, c = (axis + 1) % 3, (axis + 2) % 3
        R = np.empty_like(self.R)
        R[:, axis] = self.R[:, axis]
        np.multiply(cos, self.R[:, b], out=R[:, b])
        R[:, b] += sin * self.R[:, c]
        np.multiply(cos, self.R[:, c], out=R[:, c])
        R[:, c] -= sin * self.R[:, b]
        return Poses(R, self.p)

    def adjoint_columns(self, out: np.ndarray) -> None:
        """The first columns of ``Ad(T) = [[R, hat(p) R], [0, R]]`` per row, written into ``out``
        (columns <= 6, rows 3 or 6, N), which holds zeros where Ad does."""
        r = self.R.transpose(1, 0, 2)  # r[c] = column c of R, (3, N)
        width, k = out.shape[0], out.shape[1]
        out[: min(width, 3), :3] = r[:width]
        if width > 3:
            p0, p1, p2 = self.p
            rot = out[3:width]
            rot[:, 0] = p1 * r[: width - 3, 2] - p2 * r[: width - 3, 1]
            rot[:, 1] = p2 * r[: width - 3, 0] - p0 * r[: width - 3, 2]
            rot[:, 2] = p0 * r[: width - 3, 1] - p1 * r[: width - 3, 0]
            if k == 6:
                rot[:, 3:] = r[: width - 3]
