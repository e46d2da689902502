"""The identification's shortcuts give what the long way does: the structural rank that spares
the normal equations their second pass, the stop at a step within the noise, and the memory one
linearisation's blocks lend the next (engine/reduction.py, solver.py, equations.py)."""

import numpy as np
import pytest
from conftest import arm, dataset, perturbed

import modcal_pin.engine.solver as solver_module
from modcal_pin.engine.equations import BlockMemory, Equations, Weighting
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, identify
from modcal_pin.engine.reduction import QR_EQUATIONS

OPTIONS = IdentifyOptions(noise_m=5e-5, noise_rad=1e-4)


def noisy_problem(name: str, poses: int, measure: str = "pose", known: bool = True) -> Problem:
    model = arm(name)
    truth, _ = perturbed(model, seed=4)
    data = dataset(truth, poses, seed=5, measure=measure, noise_m=5e-5, noise_rad=1e-4)
    layout = error_layout(model) if known else error_layout(model, tool=False)
    return Problem(model, data, layout, known_base=known, known_marker=known)


@pytest.mark.parametrize(
    "name,measure,known",
    [("panda", "pose", True), ("ur10", "pose", False), ("panda", "position", True)],
)
def test_the_structural_rank_changes_nothing_but_the_passes(monkeypatch, name, measure, known):
    """With and without the known rank, on data the normal equations reduce (more equations
    than one QR step takes): the same fit to the last bit."""
    problem = noisy_problem(name, QR_EQUATIONS // 3 + 200, measure, known)
    bounded = identify(problem, OPTIONS)
    monkeypatch.setattr(solver_module.Solver, "know_rank", lambda self, structural: None)
    checked = identify(problem, OPTIONS)
    assert bounded.convergence.iterations == checked.convergence.iterations
    assert np.array_equal(bounded.fit.parameters.values, checked.fit.parameters.values)
    assert np.array_equal(bounded.statistics.covariance, checked.statistics.covariance)
    assert np.array_equal(bounded.statistics.singular_values, checked.statistics.singular_values)


@pytest.mark.parametrize("name,poses", [("ur10", 100), ("panda", 900)])
def test_a_stop_within_the_noise_is_where_the_fit_would_go_on_to(monkeypatch, name, poses):
    """The fit that stops at a Gauss-Newton step below a thousandth of its std is within that of
    the fit that iterates on to ``step_tol``."""
    problem = noisy_problem(name, poses)
    early = identify(problem, OPTIONS)
    monkeypatch.setattr(solver_module, "STEP_STD_RTOL", 0.0)
    on = identify(problem, OPTIONS)
    assert early.convergence.converged and on.convergence.converged
    assert early.convergence.iterations <= on.convergence.iterations
    covariance = on.statistics.covariance
    lam, U = np.linalg.eigh(covariance)
    seen = lam > 1e-12 * lam[-1]
    moved = (
        U[:, seen].T @ (early.fit.parameters.values - on.fit.parameters.values) / np.sqrt(lam[seen])
    )
    assert np.max(np.abs(moved)) <= 1e-3


def test_lent_memory_comes_back_zero_and_blocks_are_the_same():
    rng = np.random.default_rng(0)
    residuals = rng.normal(size=(5000, 3))
    columns = rng.normal(size=(4, 3, 5000))

    def jacobian_rows(rows, out):
        out[:2] = columns[:2, :, rows]  # two columns only: the others stay as lent

    weighting = Weighting.of(np.full((5000, 3), 2.0), np.ones(4))
    memory = BlockMemory()
    memory.lend(4 * 5 * 3 * 5000)[:] = np.nan  # what an earlier linearisation left
    lent = [b.copy() for b in Equations(residuals, jacobian_rows, weighting, memory=memory)()]
    own = list(Equations(residuals, jacobian_rows, weighting)())
    assert len(lent) == len(own) > 1
    for a, b in zip(lent, own):
        assert np.array_equal(a, b)
