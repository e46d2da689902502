"""The identifiable subspace of a linearised problem, with the registration served first (the
gauge).

Which frame the data are in cannot be told from the data: a device frame near the base is the
same transform as an error of the first joints' placements, and a marker offset is the same as a
tool-mount error. So the registration columns ``A_R`` take every direction they can explain,
and the robot columns keep only what they cannot: the robot's directions are the right singular
vectors of ``(I - U_R U_R^T) A_B``, its columns with the registration's range ``U_R`` projected
out. A step is then the least-squares solution on ``[A_R V_R, A_B V_B]``; within the robot its
unidentifiable directions stay at zero (minimum norm in the solver's metric).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False, repr=False)
class Subspace:
    """``basis`` (n, r): orthonormal identifiable directions in scaled parameters, registration
    first; ``null`` (d, n): the free parameters' unidentifiable directions (rows);
    ``singular_values``: those of ``A_R`` and of the projected ``A_B``, largest first;
    ``robot_singular_values``: those of the projected ``A_B`` kept in ``basis``, largest first
    (what the robot's observability indices are made of)."""

    basis: np.ndarray
    null: np.ndarray
    singular_values: np.ndarray
    robot_singular_values: np.ndarray

    @property
    def rank(self) -> int:
        return self.basis.shape[1]


def _svd(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Singular values, right vectors (rows) and left vectors of ``M``. LAPACK's divide and conquer
    (``gesdd``) fails to converge on a rare matrix; the transpose has the same decomposition and
    is tried then."""
    if M.shape[1] == 0:
        return np.zeros(0), np.zeros((0, 0)), np.zeros((M.shape[0], 0))
    try:
        U, s, Vt = np.linalg.svd(M, full_matrices=False)
    except np.linalg.LinAlgError:
        V, s, Ut = np.linalg.svd(M.T, full_matrices=False)
        U, Vt = Ut.T, V.T
    return s, Vt, U


@dataclass(frozen=True, eq=False, repr=False)
class Decomposition:
    """The singular value decompositions behind :func:`registration_first`, computed once and cut
    at any threshold (:meth:`cut`): the registration's columns, then the robot's with the
    registration's numerically identified range projected out."""

    n: int
    reg_cols: np.ndarray
    rob_cols: np.ndarray
    s_r: np.ndarray
    Vt_r: np.ndarray
    keep_r: int
    s_b: np.ndarray
    Vt_b: np.ndarray
    numeric: float  # the numerical threshold: rtol times the largest singular value

    @property
    def numeric_rank(self) -> int:
        """The number of numerically identifiable directions (what :meth:`cut` keeps at 0)."""
        return self.keep_r + int(np.sum(self.s_b > self.numeric))

    def cut(self, floor: float = 0.0, registration_floor: float = 0.0) -> Subspace:
        """The identifiable subspace: directions above the numerical threshold and, for the
        robot's, above ``floor`` (an absolute threshold); the registration's above
        ``registration_floor`` (0 by default: a device frame is fitted however weakly it is seen;
        a contact's tool point and planes are not). A registration direction cut is left where it
        is, and the robot does not take it."""
        keep_b = int(np.sum(self.s_b > max(self.numeric, floor)))

        def embed(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
            out = np.zeros((rows.shape[0], self.n))
            out[:, cols] = rows
            return out

        reg, rob = self.reg_cols, self.rob_cols
        keep_r = int(np.sum(self.s_r[: self.keep_r] > registration_floor))
        basis = np.vstack([embed(self.Vt_r[:keep_r], reg), embed(self.Vt_b[:keep_b], rob)]).T
        null = np.vstack([embed(self.Vt_r[keep_r:], reg), embed(self.Vt_b[keep_b:], rob)])
        values = np.sort(np.concatenate([self.s_r, self.s_b]))[::-1]
        return Subspace(basis, null, values, self.s_b[:keep_b])


def decompose(
    A: np.ndarray, registration: np.ndarray, free: np.ndarray, rtol: float
) -> Decomposition:
    """The decompositions of the free columns of ``A`` (m, n), registration columns first
    (``registration`` and ``free``: boolean masks over the n parameters); directions count above
    ``rtol`` times the largest singular value."""
    reg_cols = np.flatnonzero(registration & free)
    rob_cols = np.flatnonzero(~registration & free)
    A_b = A[:, rob_cols]
    s_r, Vt_r, U_r = _svd(A[:, reg_cols])
    # the threshold's reference: the largest singular value of A is at least every column's norm
    top = max(
        s_r[0] if s_r.size else 0.0, float(np.linalg.norm(A_b, axis=0).max()) if A_b.size else 0.0
    )
    numeric = rtol * top if top > 0 else np.inf
    keep_r = int(np.sum(s_r > numeric))
    U_r = U_r[:, :keep_r]
    s_b, Vt_b, _ = _svd(A_b - U_r @ (U_r.T @ A_b))
    return Decomposition(A.shape[1], reg_cols, rob_cols, s_r, Vt_r, keep_r, s_b, Vt_b, numeric)


def registration_first(
    A: np.ndarray, registration: np.ndarray, free: np.ndarray, rtol: float, floor: float = 0.0
) -> Subspace:
    """The identifiable subspace of the free columns of ``A`` (m, n), registration columns first
    (:func:`decompose`, then :meth:`Decomposition.cut` at ``floor``)."""
    return decompose(A, registration, free, rtol).cut(floor)
