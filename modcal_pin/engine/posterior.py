"""The posterior of an identification: the variance factor and the covariance in the identified
subspace."""

from __future__ import annotations

import numpy as np

from .reduction import Reduced
from .solver import Solver, State


def posterior(
    solver: Solver, state: State, problem: Reduced, basis: np.ndarray
) -> tuple[float, np.ndarray]:
    """The variance factor of the data and the covariance of the subspace coordinates.

    Without a prior: ``s2 = |r|^2 / (m - r)`` and ``s2 (B^T B)^-1`` with ``B = R V``. With one, the
    posterior ``(B^T B / s2 + P^T P)^-1`` (``P``: the prior's rows in the subspace), whose data
    degrees of freedom are ``m - trace(Sigma B^T B / s2)`` (the prior takes its share)."""
    B = problem.R @ basis
    data_normal = B.T @ B
    if solver.prior is None:
        sigma2 = problem.residual_norm2 / max(problem.m - basis.shape[1], 1)
        return sigma2, np.linalg.pinv(data_normal, hermitian=True) * sigma2
    P = solver.prior_equations(state)[0] @ basis
    sigma2 = problem.residual_norm2 / max(problem.m - basis.shape[1], 1)
    for _ in range(3):  # the degrees of freedom depend on the factor: a few fixed-point passes
        covariance = np.linalg.pinv(data_normal / sigma2 + P.T @ P, hermitian=True)
        dof = problem.m - float(np.trace(covariance @ data_normal)) / sigma2
        sigma2 = problem.residual_norm2 / max(dof, 1.0)
    return sigma2, np.linalg.pinv(data_normal / sigma2 + P.T @ P, hermitian=True)
