"""The steps of a fit that robots and kits share, on one :class:`~modcal_pin.engine.solver.Solver`.

1. :func:`registered_start`: the nominal point with its registration in closed form, then
   fitted alone (what the nominal predicts, seen as well as the device frame allows);
2. :func:`fit`: everything free; with noise to estimate, reweighted and refitted until each
   group's variance factor is one (:mod:`modcal_pin.engine.variance_components`);
3. the end settled: what the iterations moved along directions the final point judges
   unidentifiable set back to nominal, when that costs nothing (:meth:`Solver.settle`);
4. the posterior at the final point: the identified subspace, the variance factor and the
   covariance of every parameter (SI), the prior included (:mod:`modcal_pin.engine.posterior`).
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from dataclasses import dataclass

import numpy as np
from threadpoolctl import ThreadpoolController

from ..exceptions import counted
from .noise_groups import NoiseGroup, noise_groups
from .parameterisation import State
from .posterior import posterior
from .solver import ITERATION_LIMIT, Solver
from .subspace import Subspace
from .variance_components import estimated_fit, group_noise, rescale_once

# the BLAS and OpenMP libraries loaded with numpy and Pinocchio, found once: threadpoolctl's scan
# of the loaded libraries (10-15 ms) would otherwise be the first fit's
_BLAS = ThreadpoolController()


def single_threaded_blas() -> AbstractContextManager:
    """A context in which BLAS runs on one thread: the solver's matrices are tall and thin (n <= a
    few hundred columns), where threads gain little on an idle machine and lose badly on a busy one
    (a 24,000 x 61 QR: 0.044 s on one thread, 0.80 s on two while another process kept a core
    busy)."""
    return _BLAS.limit(limits=1)


@dataclass(frozen=True, eq=False, repr=False)
class NoiseToEstimate:
    """Which noise levels the fit estimates from its residuals (the others are given)."""

    position: bool
    orientation: bool


@dataclass(frozen=True, eq=False, repr=False)
class Fit:
    """A finished fit: its final ``state``, how the iterations went (``summary``: iterations,
    converged, stop_reason, step_norms, costs), the noise groups estimated and the refits
    (``rounds``), the identified ``subspace``, the variance factor ``sigma2``, the
    ``covariance`` (n, n) of every parameter in SI units, and the groups whose noise the data
    could not estimate (``unestimated``: no redundancy left; they keep their last weights)."""

    state: State
    summary: dict
    groups: tuple[NoiseGroup, ...]
    rounds: int
    subspace: Subspace
    sigma2: float
    covariance: np.ndarray
    unestimated: tuple[str, ...] = ()

    @property
    def std(self) -> np.ndarray:
        """The standard deviation of every parameter [m or rad]."""
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))

    def warnings(self) -> list[str]:
        """What the user should know of how the fit ended."""
        summary, out = self.summary, []
        if self.unestimated:
            out.append(
                f"the noise of {', '.join(self.unestimated)} could not be estimated: every one of "
                "its equations went into the fit (no redundancy left), so it weighs at its last "
                "estimate; measure more, or state the noise (--noise-mm, --noise-mrad)"
            )
        if summary["converged"]:
            return out
        return out + [
            f"the identification did not converge ({summary['stop_reason']}, "
            f"{counted(summary['iterations'], 'iteration')}): the result is the last point "
            'reached, not a minimum; allow more iterations, try damping="lm", or check the data '
            "(the report's costs and step norms)"
        ]


def nominal_state(solver: Solver) -> State:
    """The nominal point: no errors, the registration at the identity."""
    T = solver.parameterisation.nominal_transforms.copy()
    return solver.state(T, np.zeros(len(solver.layout.blocks)))


def registered_start(solver: Solver, nominal: State) -> State:
    """``nominal`` with its registration in closed form and then fitted alone (itself when the
    registration is known)."""
    registration = solver.layout.is_registration
    if not registration.any():
        return nominal
    T = solver.parameterisation.registered(nominal.T, nominal.linearization)
    state, _ = solver.run(solver.state(T, nominal.offsets), registration)
    return state


def fit(solver: Solver, start: State, estimate: NoiseToEstimate) -> Fit:
    """Everything free from ``start``, the noise of ``estimate`` estimated on the way."""
    param = solver.parameterisation
    state, summary = solver.run(start, np.ones(solver.layout.size, bool))
    own = getattr(param, "noise_groups", None)  # rows of several kinds
    groups = (
        own(estimate.position, estimate.orientation)
        if own is not None
        else noise_groups(
            param.point_index, param.keys, param.k, estimate.position, estimate.orientation
        )
    )
    rounds = 0
    unestimated: tuple[str, ...] = ()
    if groups and summary["stop_reason"] != ITERATION_LIMIT:  # refits go on where this one stopped
        state, summary, rounds, unestimated = estimated_fit(solver, state, summary, groups)
    elif groups:  # a fit cut short is reported where it stopped, with the noise its residuals show
        rescale_once(solver, state, groups)
    free = np.ones(solver.layout.size, bool)
    state, summary = solver.settle(state, free, summary)
    problem = solver.reduced(state)
    sub = solver.start_subspace or solver.subspace_at(state, free)
    sigma2, covariance_z = posterior(solver, state, problem, sub.basis)
    scale = solver.scale
    covariance = sub.basis @ covariance_z @ sub.basis.T * np.outer(scale, scale)
    return Fit(state, summary, groups, rounds, sub, float(sigma2), covariance, unestimated)


def noise_report(solver: Solver, fitted: Fit) -> dict:
    """The noise levels that weighted the final fit: estimated per group, and those given."""
    options, param = solver.options, solver.parameterisation
    given: dict[str, float | str] = {}
    if options.noise_m is not None and param.position_sigma is None:
        given["position"] = options.noise_m
    if param.position_sigma is not None:
        given["position"] = "per-row sigmas of the data"
    if options.noise_rad is not None and param.k == 6:
        given["orientation"] = options.noise_rad
    return {
        "estimated": group_noise(solver, fitted.groups),
        "not_estimated": list(fitted.unestimated),
        "given": given,
        "rounds": fitted.rounds,
        "units": "m per position axis, rad per rotation axis",
    }
