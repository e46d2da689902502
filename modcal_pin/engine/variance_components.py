"""Noise levels estimated from the residuals: variance components (Helmert / Foerstner).

When the user states no noise, the residuals are split into groups that share one standard
deviation: the position axes and the rotation axes, each per measured point (frame or marker)
when there are several. After a fit, a group's variance factor is its weighted squared residual
``Omega_g`` over its redundancy ``r_g = m_g - trace(Sigma N_g)``: ``m_g`` its equations, ``N_g`` its
share of the normal matrix in the identified subspace, ``Sigma`` the posterior covariance of the
subspace coordinates (the prior's rows included). The group's weights are divided by the square
root of its factor and the fit is run again, until every factor is within :data:`FACTOR_RTOL` of 1:
the normalised cost of every group is then one, and its noise is the estimate. No estimate goes
below :data:`NOISE_FLOOR` (noise-free simulations). A group whose redundancy is below
:data:`MIN_REDUNDANCY` (every one of its equations spent on the fit: few touches of many
directions) keeps its weights: its residuals say nothing of its noise.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .noise_groups import NoiseGroup
from .parameterisation import State
from .solver import Solver

FACTOR_RTOL = 0.02
MAX_ROUNDS = 12
MIN_REDUNDANCY = 1.0  # a group with less cannot tell its noise from its fit: its weights stay
NOISE_FLOOR = (
    1e-8  # m or rad: an estimate never goes below (noise-free data would weigh without bound)
)


def variance_factors(
    groups: tuple[NoiseGroup, ...],
    weighted_residuals: np.ndarray,
    jacobian_blocks: Iterable[tuple[slice, np.ndarray]],
    basis: np.ndarray,
    prior_normal: np.ndarray | None,
) -> np.ndarray:
    """Each group's variance factor ``Omega_g / r_g`` at the current weights (NaN where ``r_g`` is
    below :data:`MIN_REDUNDANCY`: the group's residuals cannot tell its noise).

    ``weighted_residuals`` (N, k); ``jacobian_blocks`` yields (rows, A) with ``A`` (n, k, len) the
    weighted Jacobian of those rows in the solver's metric; ``basis`` (n, r) the identified
    subspace; ``prior_normal`` (r, r) the prior's normal matrix in it (None: no prior)."""
    r = basis.shape[1]
    normals = np.zeros((len(groups), r, r))
    member = np.full((len(groups), weighted_residuals.shape[0]), False)
    for g, group in enumerate(groups):
        member[g, group.rows] = True
    for rows, A in jacobian_blocks if r else ():
        projected = np.tensordot(basis, A, axes=(0, 0))  # (r, k, len), by BLAS
        for g, group in enumerate(groups):
            inside = member[g, rows]
            if inside.any():
                B = projected[:, group.components, inside].reshape(r, -1)
                normals[g] += B @ B.T
    total = normals.sum(axis=0) + (prior_normal if prior_normal is not None else 0.0)
    covariance = np.linalg.pinv(total) if r else total
    factors = np.empty(len(groups))
    for g, group in enumerate(groups):
        part = weighted_residuals[group.rows, group.components]
        redundancy = part.size - float(np.trace(covariance @ normals[g]))
        factors[g] = float(np.sum(part**2)) / redundancy if redundancy >= MIN_REDUNDANCY else np.nan
    return factors


def converged(factors: np.ndarray) -> bool:
    return bool(np.all(np.abs(factors - 1.0) <= FACTOR_RTOL))


def estimated_fit(
    solver: Solver, state: State, summary: dict, groups: tuple[NoiseGroup, ...]
) -> tuple[State, dict, int, tuple[str, ...]]:
    """Reweight and refit until the variance factors of ``groups`` are one (at most
    :data:`MAX_ROUNDS` rounds). ``solver`` (:class:`~modcal_pin.engine.solver.Solver`) fitted
    ``state`` with its weights as they are; returns the final state and summary (iterations added
    up), the number of refits and the groups whose noise the last round could not estimate (they
    keep their weights)."""
    free = np.ones(solver.layout.size, bool)
    iterations, rounds = summary["iterations"], 0
    unestimated: tuple[str, ...] = ()
    while rounds < MAX_ROUNDS:
        factors = _factors(solver, state, groups, free)
        unestimated = tuple(g.name for g, f in zip(groups, factors) if np.isnan(f))
        floored = [
            solver.objective.w[g.rows[0], g.components.start] >= 1.0 / NOISE_FLOOR and f < 1.0
            for g, f in zip(groups, factors)
        ]
        factors = np.where(np.logical_or(floored, np.isnan(factors)), 1.0, factors)
        if converged(factors):
            break
        rounds += 1
        reweight(solver, groups, factors)
        state.problem = None
        state, summary = solver.run(state, free)
        iterations += summary["iterations"]
    return state, dict(summary, iterations=iterations), rounds, unestimated


def reweight(solver: Solver, groups: tuple[NoiseGroup, ...], factors: np.ndarray) -> None:
    """Divide each group's weights by the square root of its variance factor (at most 1 /
    :data:`NOISE_FLOOR`)."""
    for group, factor in zip(groups, factors):
        weights = solver.objective.w[group.rows, group.components] / np.sqrt(factor)
        solver.objective.w[group.rows, group.components] = np.minimum(weights, 1.0 / NOISE_FLOOR)


def rescale_once(solver: Solver, state: State, groups: tuple[NoiseGroup, ...]) -> None:
    """The groups' noise set from the residuals at ``state`` without a refit (a fit that stopped
    short: its noise still tells how far off it is)."""
    factors = _factors(solver, state, groups, np.ones(solver.layout.size, bool))
    reweight(solver, groups, np.nan_to_num(factors, nan=1.0))
    state.problem = None


def _factors(
    solver: Solver, state: State, groups: tuple[NoiseGroup, ...], free: np.ndarray
) -> np.ndarray:
    objective = solver.objective
    root = np.sqrt(objective.robust_weights(state.linearization.residuals))[:, None]
    weights = objective.w * root
    basis = solver.subspace_at(state, free).basis
    prior = None
    if solver.prior is not None:
        P = solver.prior_equations(state)[0] @ basis
        prior = P.T @ P

    def weighted_blocks():
        for rows, J in solver.jacobian_blocks(state):
            yield (
                rows,
                np.transpose(J, (2, 1, 0)) * weights[rows].T[None] * solver.scale[:, None, None],
            )  # (n, k, len)

    return variance_factors(
        groups, state.linearization.residuals * weights, weighted_blocks(), basis, prior
    )


def group_noise(solver: Solver, groups: tuple[NoiseGroup, ...]) -> dict[str, float]:
    """The noise level of each group at the solver's current weights [m or rad per axis]."""
    return {
        g.name: float(1.0 / solver.objective.w[g.rows[0], g.components.start])
        for g in groups
        if g.rows.size
    }
