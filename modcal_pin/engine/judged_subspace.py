"""Which directions a linearised problem determines well enough to fit: the judgement a
:class:`~modcal_pin.engine.solver.Solver` makes at every iteration.

A direction is fitted when its standard deviation at the noise level is at most ``max_std``. The
noise is estimated from the residuals (an a-posteriori estimate), and far from a fit those
residuals are mostly the model's own error. Judged at them alone, a problem with few equations
per direction cuts exactly the directions that would remove that error, and stops where it
started. So the noise is the smaller of two estimates:

- the residuals at the point, over their degrees of freedom;
- an upper bound of what they would be after a step over every numerically identifiable
  direction (the step the iterations take, the prior's rows included): the rest of that
  least-squares step over the 1 % quantile of the chi-square law with its degrees of freedom (a
  99 % upper bound). With few degrees of freedom the bound is pessimistic; with many it is close
  to the rest's own estimate.

Near a fit the two agree, and the judgement is the residuals' own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .diagnostics import chi2_quantile
from .error_model import ErrorLayout
from .reduction import Reduced
from .subspace import Decomposition, Subspace, decompose

if TYPE_CHECKING:
    from .options import IdentifyOptions

BOUND_QUANTILE = 0.01  # the chi-square quantile that bounds the noise after a full step


class JudgedSubspace:
    """The identifiable subspace of a solver's linearised problems (:meth:`at`), within a basis
    when one is kept (:meth:`keep_within`)."""

    def __init__(self, layout: ErrorLayout, options: IdentifyOptions, judged_registration: bool):
        """``judged_registration``: the registration's directions are judged too (a contact's
        tool point and planes), at ``max_std`` and the noise the weights state (the residuals'
        own noise, far from a fit, would cut every direction there); else all are fitted."""
        self.layout, self.options = layout, options
        max_std = options.max_std
        self.registration_floor = 1.0 / max_std if judged_registration and max_std else 0.0
        self.within: np.ndarray | None = None  # (n, s): the directions a fit may move; None: all
        self._outside_cache: dict[bytes, np.ndarray] = {}

    def at(self, problem: Reduced, free: np.ndarray, stepped: Reduced | None = None) -> Subspace:
        """The identifiable subspace of ``problem`` (the rows that identify directions): the
        numerically identifiable directions of the ``free`` parameters, less those whose standard
        deviation at the noise (:func:`judging_noise`; ``stepped``: the problem a step solves,
        default ``problem``) would exceed ``max_std``. Computed on the n x n factor: the same
        singular values and directions."""
        decomposition, V = self._decomposition(problem.R, free)
        if not self.options.max_std:
            return self._lifted(decomposition.cut(), V, free)
        full = self._lifted(decomposition.cut(0.0, self.registration_floor), V, free)
        noise = judging_noise(
            problem, problem if stepped is None else stepped, full, decomposition.numeric_rank
        )
        floor = noise / self.options.max_std
        return self._lifted(decomposition.cut(floor, self.registration_floor), V, free)

    def above(self, R: np.ndarray, free: np.ndarray, floor: float) -> Subspace:
        """The directions of the factor ``R`` above the absolute threshold ``floor``."""
        decomposition, V = self._decomposition(R, free)
        return self._lifted(decomposition.cut(floor, self.registration_floor), V, free)

    def keep_within(self, basis: np.ndarray) -> None:
        """Keep every fit within the directions ``basis`` (n, s), orthonormal columns, each on the
        registration or on the rest (:func:`registration_first` gives such bases)."""
        self.within, self._outside_cache = basis, {}

    def _decomposition(
        self, R: np.ndarray, free: np.ndarray
    ) -> tuple[Decomposition, np.ndarray | None]:
        """The decomposition of ``R``'s free columns, or of ``R`` within :attr:`within` (a
        parameterisation's directions identifiable to first order at its nominal: a kit's socket
        and connector errors that meet in every assembly are one to first order, and what only
        second-order effects tell apart would be fitted slowly and to no purpose) with that
        basis's columns (None without)."""
        registration, rtol = self.layout.is_registration, self.options.rank_rtol
        if self.within is None:
            return decompose(R, registration, free, rtol), None
        V = self.within[:, np.all((self.within != 0) <= free[:, None], axis=0)]
        inside = decompose(
            R @ V, np.any(V[registration] != 0, axis=0), np.ones(V.shape[1], bool), rtol
        )
        return inside, V

    def _lifted(self, sub: Subspace, V: np.ndarray | None, free: np.ndarray) -> Subspace:
        """``sub`` in the parameters' coordinates (from :attr:`within`'s when ``V`` is given)."""
        if V is None:
            return sub
        null = np.vstack([sub.null @ V.T, self._outside(V, free)])
        return Subspace(V @ sub.basis, null, sub.singular_values, sub.robot_singular_values)

    def _outside(self, V: np.ndarray, free: np.ndarray) -> np.ndarray:
        """Orthonormal rows spanning the ``free`` parameters' directions outside ``V`` (kept per
        mask: they do not change between iterations)."""
        key = free.tobytes()
        if key not in self._outside_cache:
            n = len(free)
            if V.shape[1] >= free.sum():
                self._outside_cache[key] = np.zeros((0, n))
            else:
                _, s, Vt = np.linalg.svd(np.eye(n)[free] - (V @ V.T)[free], full_matrices=False)
                self._outside_cache[key] = Vt[s > 0.5]
        return self._outside_cache[key]


def judging_noise(problem: Reduced, stepped: Reduced, full: Subspace, numeric_rank: int) -> float:
    """The noise level (in units of the weights' noise) directions are judged at: the smaller of
    the residuals' own estimate at the point (over ``m`` less the ``numeric_rank``) and the bound
    on the residuals after the step ``stepped`` takes over ``full`` (every numerically
    identifiable direction), both on ``problem``'s rows (module docstring)."""
    current = float(np.sqrt(problem.residual_norm2 / max(problem.m - numeric_rank, 1)))
    dof = problem.m - full.rank
    if dof <= 0:
        return current
    quantile = chi2_quantile(BOUND_QUANTILE, dof)
    if problem.rest >= current**2 * quantile:  # no step leaves less: the bound is above
        return current
    step = np.linalg.lstsq(stepped.R @ full.basis, stepped.z, rcond=None)[0]
    rest = problem.z - problem.R @ (full.basis @ step)
    return min(float(np.sqrt((rest @ rest + problem.rest) / quantile)), current)
