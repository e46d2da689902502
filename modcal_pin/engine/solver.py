"""The iterations of an identification on one parameterisation (used by :mod:`identify` and the kit
fit, :mod:`modcal_pin.kit.fit`).

A :class:`Solver` holds what does not change between iterations (the parameterisation: what the
parameters predict, :mod:`modcal_pin.engine.parameterisation`; the weighted objective; the prior);
:meth:`Solver.run` iterates from a state with a chosen subset of the parameters free: each
iteration linearises at the current point, takes the identifiable subspace there (registration
first, :mod:`modcal_pin.engine.subspace`, judged by :mod:`modcal_pin.engine.judged_subspace`), and
composes the least-squares step in it onto the block transforms. With a prior
(:mod:`modcal_pin.engine.priors`) the step solves the data's rows and the prior's rows together,
and the cost is their sum. :meth:`Solver.settle` sets back to nominal what a fit's iterations moved
along directions its final point judges unidentifiable, when that costs the fit nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import InvalidValueError
from ..robot.kinematics import row_blocks
from ..robot.spatial import rigid_inverse
from .equations import BlockMemory, Equations
from .judged_subspace import JudgedSubspace
from .objective import Objective, residual_weights
from .parameterisation import AlignedPoseRows, Parameterisation, State, composed
from .priors import Prior
from .reduction import Reduced, stacked
from .subspace import Subspace

if TYPE_CHECKING:
    from .options import IdentifyOptions

STATIONARY_RTOL = (
    1e-2  # a stop where a linearised step would still remove more of the cost is no convergence
)
ITERATION_LIMIT = "reached the iteration limit"
SETTLE_ROUNDS = 3  # refits after moved directions were set back to nominal
SETTLE_RTOL = 1e-2  # of max_std: a move along unidentifiable directions that is set back
SETTLE_COST_RTOL = 1e-3  # the refit after a reset is kept when its cost is within this of the fit
STEP_STD_RTOL = 1e-3  # a Gauss-Newton step shorter than this many of its own std ends the fit


class Solver:
    """Iterations on one parameterisation; :meth:`run` frees a subset of the parameters."""

    def __init__(
        self,
        parameterisation: Parameterisation,
        options: IdentifyOptions,
        progress: Callable[[int, float, float], None] | None = None,
    ):
        layout = parameterisation.layout
        self.parameterisation, self.options, self.progress, self.layout = (
            parameterisation,
            options,
            progress,
            layout,
        )
        self.first_order = options.update == "first_order"
        self.scale = np.where(layout.is_length, options.length_unit_m, 1.0) / getattr(
            parameterisation, "parameter_torques", 1.0
        )  # a compliance's unit: one radian (or metre) of deflection at its typical torque
        own = getattr(parameterisation, "residual_weights", None)  # rows of several kinds
        weights = (
            own(*options.weighting_noise)
            if own is not None
            else residual_weights(
                parameterisation.position_sigma,
                parameterisation.rows,
                parameterisation.k,
                *options.weighting_noise,
            )
        )
        self.objective = Objective(weights, options.loss, options.loss_scale, self.scale)
        use_prior = options.prior and not self.first_order
        std = options.tolerances.std(layout)
        self.prior = Prior(layout, std, self.scale, parameterisation.known) if use_prior else None
        self.start_subspace: Subspace | None = None
        self._judged: tuple[Reduced, bytes, Subspace] | None = None  # subspace_at's last
        self.judge = JudgedSubspace(
            layout, options, getattr(parameterisation, "judged_registration", False)
        )
        self._last: tuple[State, Equations] | None = None  # the last reduction's point, equations
        self._memory = BlockMemory()  # of the last reduction's blocks, lent again to the next
        self._most: int | None = None  # the data equations' rank at most, anywhere (know_rank)
        # pose rows that follow from their translation rows and align (a runtime protocol check
        # costs tens of microseconds: made once)
        self._pose_rows: AlignedPoseRows | None = (
            parameterisation if isinstance(parameterisation, AlignedPoseRows) else None
        )

    def values(self, state: State) -> np.ndarray:
        """The parameter values at ``state`` (layout order, SI; kept on the state)."""
        if state.values is None:
            state.values = self.parameterisation.parameters(state.T, state.offsets)
        return state.values

    def prior_cost(self, state: State) -> float:
        """The prior's share of the cost at ``state`` (0 without a prior)."""
        return 0.0 if self.prior is None else self.prior.cost(self.values(state))

    def cost(self, state: State) -> float:
        """The cost at ``state``: the data's (robust) weighted squares plus the prior's."""
        return self.objective.cost(state.linearization.residuals) + self.prior_cost(state)

    def prior_equations(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """The prior's rows ``A dz ~ y`` at ``state`` (needs a prior)."""
        if self.prior is None:
            raise InvalidValueError("internal: prior equations asked of a solver without a prior")
        return self.prior.equations(self.values(state), self._relative_transforms(state))

    def _relative_transforms(self, state: State) -> np.ndarray:
        """``T0^-1 T`` per block (nb, 4, 4)."""
        return (rigid_inverse(self.parameterisation.nominal_transforms) @ state.T).reshape(-1, 4, 4)

    def identifying(self, problem: Reduced, state: State) -> Reduced:
        """The rows that identify directions: the data's, and what an earlier fit knew."""
        if self.prior is None:
            return problem
        known = self.prior.known_equations(self.values(state), self._relative_transforms(state))
        return problem if known is None else stacked(problem, *known)

    def with_prior(self, problem: Reduced, state: State) -> Reduced:
        """The data's reduced problem with the prior's rows at ``state`` stacked below (itself
        without a prior)."""
        return problem if self.prior is None else stacked(problem, *self.prior_equations(state))

    def state(self, T: np.ndarray, off: np.ndarray) -> State:
        """The point ``T``, ``off`` with its residuals; the Jacobian is evaluated when a step needs
        it, a block of rows at a time (:meth:`jacobian_blocks`)."""
        model = self.parameterisation.build(T, off, rigid=not self.first_order)
        return State(T, off, model, self.parameterisation.evaluate(model, T, off))

    def reduced(self, state: State) -> Reduced:
        """The linearised weighted problem at ``state``, reduced to its triangular factor (kept on
        the state: the factorisation is the solver's largest cost). Pose rows whose Jacobian's
        rotation rows follow from its translation rows (``rotation_rows``) are reduced by their
        translation rows, aligned with the device frame where the parameterisation can, when the
        weights allow both (one weight per row on the translation axes and one on the rotation
        axes, in one ratio)."""
        if state.problem is None or state.problem_scale != self.objective.c:
            param = self.parameterisation
            rotation = None  # pose rows by their translation rows, where the weights allow
            posed = self._pose_rows
            if posed is not None and posed.rotation_rows is not None:
                rotation = self.objective.rotation_rows(posed.rotation_rows)
            aligner = self._aligned() if rotation is not None else None
            self._last = None  # (its blocks go before the next are made)
            equations = self.objective.equations(
                state.linearization.residuals
                if aligner is None
                else aligner.aligned_residuals(state),
                self._jacobian_rows(state, aligner is not None),
                getattr(param, "row_blocks", None),
                rotation,
                self._memory,
            )
            state.problem = equations.reduced(
                self.objective.equation_count, self.options.rank_rtol, self._most
            )
            state.problem_scale = self.objective.c
            self._last = (state, equations)
        return state.problem

    def know_rank(self, structural: int) -> None:
        """The rank that well-spread poses give (:func:`~.redundancy.structural_rank`). For full
        poses of a rigid fit without compliance blocks no point's data see more directions (the
        local-POE count, ``4 r + 2 p + 6``, has no singular geometry), so a reduction whose normal
        equations resolve that many needs no second pass to know the rest are null. Positions
        have such geometry (a tool point on an axis at the nominal leaves the fit one direction
        that a perturbed point sees, weakly): there the pass stays."""
        rigid = not self.first_order and not any(b.kind == "compliance" for b in self.layout.blocks)
        self._most = structural if rigid and self.parameterisation.k == 6 else None

    def translation_rows(self, state: State) -> Iterator[tuple[slice, np.ndarray]]:
        """The Jacobian's translation rows at ``state`` in blocks of rows, as
        :meth:`jacobian_blocks` with 3 components gives them: taken from the equations of the
        last reduction when it was at ``state`` and kept them."""
        last = self._last
        kept = last[1].translation_rows() if last is not None and last[0] is state else None
        return iter(kept) if kept is not None else self.jacobian_blocks(state, 3)

    def _aligned(self) -> AlignedPoseRows | None:
        """The parameterisation, when it aligns its pose rows with the device frame (rigid models
        only), else None."""
        posed = self._pose_rows
        if self.first_order or posed is None or posed.aligned is None:
            return None
        return posed

    def jacobian_blocks(
        self, state: State, components: int | None = None
    ) -> Iterator[tuple[slice, np.ndarray]]:
        """The Jacobian at ``state`` in blocks of rows: (rows, J (len, components, n)) pairs, the
        first ``components`` of the k residual components (default all; 3: the translations).
        Pose rows come aligned with the device frame where the parameterisation can: what the
        callers take of them (normal equations and leverage per group of a row's translation or
        rotation axes, position variances) does not change when a row's axes turn."""
        k, write = components or self.parameterisation.k, self._jacobian_rows(state, True)
        for rows in row_blocks(self.parameterisation.rows):
            out = np.zeros((self.layout.size, k, rows.stop - rows.start))
            yield rows, write(rows, out)

    def _jacobian_rows(
        self, state: State, aligned: bool = False
    ) -> Callable[[slice, np.ndarray], np.ndarray]:
        """The writer of the Jacobian's rows at ``state``, aligned with the device frame when
        ``aligned`` and the parameterisation can."""
        param = self._aligned() if aligned else None
        if param is not None:
            return lambda rows, out: param.aligned_jacobian(state, rows, out)
        return lambda rows, out: self.parameterisation.jacobian(state, rows, out)

    def subspace(
        self, problem: Reduced, free: np.ndarray, stepped: Reduced | None = None
    ) -> Subspace:
        """The identifiable subspace of ``problem`` (:meth:`JudgedSubspace.at`)."""
        return self.judge.at(problem, free, stepped)

    def subspace_at(self, state: State, free: np.ndarray) -> Subspace:
        """:meth:`subspace` at ``state``, judged as an iteration there judges it (kept for the
        last reduced problem and mask: a fit's end asks for it more than once)."""
        problem, key = self.reduced(state), free.tobytes()
        last = self._judged
        if last is not None and last[0] is problem and last[1] == key:
            return last[2]
        stepped = self.with_prior(problem, state)
        sub = self.subspace(self.identifying(problem, state), free, stepped)
        self._judged = (problem, key, sub)
        return sub

    def keep_within(self, basis: np.ndarray) -> None:
        """Keep every fit within the directions ``basis`` (:meth:`JudgedSubspace.keep_within`)."""
        self.judge.keep_within(basis)

    def settle(self, state: State, free: np.ndarray, summary: dict) -> tuple[State, dict]:
        """The end of a fit (``state``, its ``summary``): the robot's parameters along directions
        an iteration moved and ``state`` judges unidentifiable set back to nominal and the fit
        run again from there, kept when it reaches the same cost (at most
        :data:`SETTLE_ROUNDS` times; nothing without ``max_std``)."""
        for _ in range(SETTLE_ROUNDS if self.options.max_std else 0):
            back = self._settled(state, free) if summary["converged"] else None
            if back is None:
                break
            settled, more = self.run(back, free)
            if not more["converged"] or settled.cost > self.cost(state) * (1 + SETTLE_COST_RTOL):
                break  # the data see what the reset undid (a curved valley): the fit stays
            state = settled
            summary = dict(
                more,
                iterations=summary["iterations"] + more["iterations"],
                step_norms=summary["step_norms"] + more["step_norms"],
                costs=summary["costs"] + more["costs"],
            )
        return state, summary

    def _settled(self, state: State, free: np.ndarray) -> State | None:
        """``state`` with the robot's parameters along the directions its own point judges
        unidentifiable set back to nominal (None when they are there already)."""
        null = self.subspace_at(state, free).null
        null = null[np.all(null[:, self.layout.is_registration] == 0.0, axis=1)]
        back = null.T @ (null @ (self.values(state) / self.scale))
        if float(np.linalg.norm(back)) <= SETTLE_RTOL * self.options.max_std:
            return None
        return self.state(
            *composed(state.T, state.offsets, -back * self.scale, self.layout, self.first_order)
        )

    def run(self, state: State, free: np.ndarray) -> tuple[State, dict]:
        """Iterate from ``state`` with the ``free`` parameters; returns the final state and a
        summary."""
        options = self.options
        self.objective.set_scale_from(state.linearization.residuals)
        state.cost = self.cost(state)
        costs, steps = [state.cost], []
        damping, iterations, sub = 1e-3, 0, None
        converged, reason = False, ITERATION_LIMIT
        for iterations in range(1, options.max_iterations + 1):
            self.objective.set_scale_from(state.linearization.residuals)
            state.cost = self.cost(state)
            problem = self.reduced(state)
            if not problem.finite():
                raise InvalidValueError("residuals or Jacobian are not finite; check the data")
            stepped = self.with_prior(problem, state)
            if sub is None or options.subspace == "current":
                sub = self.subspace(self.identifying(problem, state), free, stepped)
                self._judged = (problem, free.tobytes(), sub)  # (subspace_at's, at this point)
            problem = stepped
            trial, step, damping = self._step(state, problem, sub.basis, damping)
            steps.append(step)
            if trial is state:
                converged, reason = True, "step below tolerance"
                break
            if trial is None:
                reason = "no step reduced the cost"
                break
            if trial.cost >= state.cost and not self.first_order:
                converged = self._stationary(problem, free)
                reason = (
                    "the cost no longer decreases"
                    if converged
                    else "no step reduced the cost though the "
                    "linearised problem says one could (a start too far off, or no direction "
                    "identifiable at this point)"
                )
                break
            previous, state = state.cost, trial
            costs.append(state.cost)
            if self.progress is not None:
                self.progress(iterations, state.cost, step)
            if step <= options.step_tol:
                converged, reason = True, "step below tolerance"
                break
            if abs(previous - state.cost) <= options.cost_rtol * max(previous, 1e-300):
                converged, reason = True, "cost change below tolerance"
                break
        self.start_subspace = sub if options.subspace == "start" else None
        return state, dict(
            iterations=iterations,
            converged=converged,
            stop_reason=reason,
            step_norms=tuple(steps),
            costs=tuple(costs),
        )

    def _stationary(self, problem: Reduced, free: np.ndarray) -> bool:
        """Whether the point is a minimum of the linearised problem: a least-squares step over the
        directions that are identifiable at the noise levels given (not the a-posteriori noise,
        which far from a fit would make every direction look uncertain) removes at most
        ``STATIONARY_RTOL`` of the cost."""
        floor = 1.0 / self.options.max_std if self.options.max_std else 0.0
        sub = self.judge.above(problem.R, free, floor)
        B = problem.R @ sub.basis
        gain = float(np.sum((B @ np.linalg.lstsq(B, problem.z, rcond=None)[0]) ** 2))
        return gain <= STATIONARY_RTOL * max(problem.residual_norm2, 1e-300)

    def _step(self, state: State, problem: Reduced, V: np.ndarray, damping: float):
        """A step in the subspace ``V``: Gauss-Newton halved, or Levenberg-Marquardt damped more,
        until the cost does not grow (the paper's first-order iterations take every step). Returns
        the new state (None when no step kept the cost; ``state`` itself, not evaluated, when the
        Gauss-Newton step is below ``step_tol`` or below :data:`STEP_STD_RTOL` of its own standard
        deviation: applying it would change nothing the tolerance or the data see), the step norm
        and the damping to use next."""
        B = problem.R @ V
        H, g = B.T @ B, B.T @ problem.z
        gauss_newton = np.linalg.lstsq(B, problem.z, rcond=None)[0]
        norm = float(np.linalg.norm(V @ gauss_newton))
        if not self.first_order and (
            norm <= self.options.step_tol or _within_noise(problem, B @ gauss_newton, V.shape[1])
        ):
            return state, norm, damping
        shrink = 1.0
        for _attempt in range(30):
            if self.options.damping == "lm":
                z = np.linalg.solve(H + damping * np.diag(np.maximum(np.diag(H), 1e-300)), g)
            else:
                z = gauss_newton * shrink
            dz = V @ z
            norm = float(np.linalg.norm(dz))
            candidate = self.state(
                *composed(state.T, state.offsets, dz * self.scale, self.layout, self.first_order)
            )
            candidate.cost = self.cost(candidate)
            if np.isfinite(candidate.cost) and (
                candidate.cost <= state.cost * (1 + 1e-9) + 1e-300 or self.first_order
            ):
                return candidate, norm, max(damping / 10, 1e-12)
            damping *= 10
            shrink *= 0.5
        return None, norm, damping


def _within_noise(problem: Reduced, predicted: np.ndarray, rank: int) -> bool:
    """Whether a step that changes the linearised weighted residuals by ``predicted`` (its
    length: the step's Mahalanobis length at the weights' noise) is shorter than
    :data:`STEP_STD_RTOL` of its standard deviation at the residuals' own noise level
    (``|y|^2 / (m - rank)`` per equation)."""
    noise2 = problem.residual_norm2 / max(problem.m - rank, 1)
    return float(predicted @ predicted) <= STEP_STD_RTOL**2 * noise2
