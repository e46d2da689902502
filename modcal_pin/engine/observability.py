"""Observability indices of a calibration experiment (Sun & Hollerbach's O1-O5 and D-optimality).

All indices are functions of the singular values ``s_1 >= ... >= s_r`` of the robot's part of the
noise-weighted regressor, with the registration (device frame, markers) projected out and only the
``r`` identifiable directions kept: the square roots of the eigenvalues of the robot's information
matrix once the registration is estimated alongside (its Schur complement). Parameters are in m and
rad (the solver's metric) and residuals in units of their standard deviation, so ``s_i^-1`` is the
standard deviation of the parameter combination along direction ``i``. With ``N`` poses:

* O1 = (s_1 s_2 ... s_r)^(1/r) / sqrt(N): the root of the product of singular values, per pose;
* O2 = s_r / s_1: the inverse condition number;
* O3 = s_r: the smallest singular value;
* O4 = s_r^2 / s_1: the noise amplification index;
* O5 = 1 / (1/s_1 + ... + 1/s_r);
* D = log det of the information matrix = 2 sum(log s_i).

Larger is better for all of them. A set that leaves a direction unidentified scores 0 on O1-O5
and has no D (minus infinity).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidValueError

CRITERIA = ("O1", "O2", "O3", "O4", "O5", "D")


@dataclass(frozen=True)
class Observability:
    """Indices of one set of ``n_poses`` poses, over ``rank`` identifiable robot directions (of
    ``expected_rank`` that enough well-spread poses identify)."""

    O1: float
    O2: float
    O3: float
    O4: float
    O5: float
    D: float
    rank: int
    expected_rank: int
    n_poses: int

    def value(self, criterion: str) -> float:
        if criterion not in CRITERIA:
            raise InvalidValueError(f"criterion {criterion!r}; allowed: {CRITERIA}")
        return float(getattr(self, criterion))

    def as_dict(self) -> dict:
        """JSON-ready: D is null when the set leaves a direction unidentified."""
        out: dict = {name: float(getattr(self, name)) for name in CRITERIA[:5]}
        out["D"] = float(self.D) if np.isfinite(self.D) else None
        out.update(rank=self.rank, expected_rank=self.expected_rank, n_poses=self.n_poses)
        return out


def indices(
    singular_values: np.ndarray, n_poses: int, expected_rank: int | None = None, rtol: float = 1e-9
) -> Observability:
    """The indices from the robot's singular values (any order). ``expected_rank``: how many directions
    the set should identify (default: as many values as given); values below ``rtol`` times the
    largest count as unidentified."""
    s = np.sort(np.asarray(singular_values, dtype=float))[::-1]
    expected = len(s) if expected_rank is None else int(expected_rank)
    if s.size and not np.all(np.isfinite(s)):
        raise InvalidValueError("singular values are not finite; check the data")
    rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    if rank < expected or rank == 0:
        return Observability(0.0, 0.0, 0.0, 0.0, 0.0, -np.inf, rank, expected, n_poses)
    s = s[:rank]
    log_s = np.log(s)
    return Observability(
        O1=float(np.exp(log_s.mean()) / np.sqrt(max(n_poses, 1))),
        O2=float(s[-1] / s[0]),
        O3=float(s[-1]),
        O4=float(s[-1] ** 2 / s[0]),
        O5=float(1.0 / np.sum(1.0 / s)),
        D=float(2.0 * log_s.sum()),
        rank=rank,
        expected_rank=expected,
        n_poses=n_poses,
    )


def schur_complement(information: np.ndarray, n_registration: int) -> np.ndarray:
    """The robot's information (..., r, r) with the first ``n_registration`` coordinates (the
    registration) estimated alongside: ``M_BB - M_BR M_RR^-1 M_RB`` of ``information`` (..., p, p),
    batched over leading axes, symmetric."""
    M = np.asarray(information)
    a = n_registration
    if a == 0:
        S = M
    else:
        M_RR, M_RB, M_BB = M[..., :a, :a], M[..., :a, a:], M[..., a:, a:]
        S = M_BB - np.swapaxes(M_RB, -1, -2) @ np.linalg.pinv(M_RR, hermitian=True) @ M_RB
    return 0.5 * (S + np.swapaxes(S, -1, -2))


def schur_eigenvalues(information: np.ndarray, n_registration: int) -> np.ndarray:
    """Eigenvalues (..., r) of :func:`schur_complement`, clipped at zero."""
    return np.maximum(np.linalg.eigvalsh(schur_complement(information, n_registration)), 0.0)
