"""The noise directions are judged at (engine/judged_subspace.py): on linear problems with a known
noise, and on contact fits with few equations per direction or far from their fit, where judging
at the residuals alone cut the directions that would remove the error and left the robot at its
nominal."""

from __future__ import annotations

import json

import numpy as np
import pytest

from modcal_pin import error_layout, load_model
from modcal_pin.cli import main
from modcal_pin.engine.contact_fit import ContactProblem, contact_residuals, identify_contacts
from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.engine.judged_subspace import judging_noise
from modcal_pin.engine.reduction import Reduced, stacked
from modcal_pin.engine.subspace import Subspace
from modcal_pin.planning.contact_campaign import Campaign, contact_campaign
from modcal_pin.planning.simulate import random_errors

M, N = 60, 20


def _reduced(A: np.ndarray, y: np.ndarray) -> Reduced:
    factor = np.linalg.qr(np.column_stack([A, y]), mode="r")
    rest = float(factor[N, N] ** 2) if len(factor) > N else 0.0
    return Reduced(factor[:N, :N], factor[:N, N], rest, len(y))


def _every_direction() -> Subspace:
    return Subspace(np.eye(N), np.zeros((0, N)), np.ones(N), np.ones(N))


@pytest.fixture()
def linear():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(M, N)) @ np.diag(np.geomspace(10.0, 0.1, N))
    return A, rng.normal(size=M)  # unit noise


def test_far_from_the_fit_the_noise_is_the_bound_after_a_full_step(linear):
    A, noise = linear
    problem = _reduced(A, A @ np.full(N, 30.0) + noise)  # the residual is mostly the model's
    current = np.sqrt(problem.residual_norm2 / (M - N))
    judged = judging_noise(problem, problem, _every_direction(), N)
    assert current > 10.0
    assert 0.8 < judged < 1.6  # the unit noise, bounded above with 40 degrees of freedom


def test_at_the_fit_the_noise_is_the_residuals_own(linear):
    A, noise = linear
    rest = noise - A @ np.linalg.lstsq(A, noise, rcond=None)[0]
    problem = _reduced(A, rest)
    judged = judging_noise(problem, problem, _every_direction(), N)
    assert judged == pytest.approx(np.sqrt(rest @ rest / (M - N)), rel=1e-9)


def test_a_step_the_prior_holds_back_bounds_nothing(linear):
    """The bound is taken after the step the iterations take: a prior that holds every direction
    at its value leaves the residuals as they are, so they alone judge."""
    A, noise = linear
    problem = _reduced(A, A @ np.full(N, 30.0) + noise)
    held = stacked(problem, 1e8 * np.eye(N), np.zeros(N))
    current = np.sqrt(problem.residual_norm2 / (M - N))
    assert judging_noise(problem, held, _every_direction(), N) == pytest.approx(current)


def test_no_degrees_of_freedom_left_judges_at_the_residuals(linear):
    A, noise = linear
    problem = _reduced(A[:N], (A @ np.full(N, 30.0) + noise)[:N])
    judged = judging_noise(problem, problem, _every_direction(), N)
    assert judged == pytest.approx(np.sqrt(problem.residual_norm2))


def _flush_fit(robot: str, tool: str, base: str | None, campaign: Campaign, errors, fitted: int):
    """A fit of the first ``fitted`` flush touches of each of ``campaign``'s planes, the rest
    held out: (the result, its held-out RMS distance before and after [m])."""
    rng = np.random.default_rng(3)
    model = load_model(robot, [tool]).seen_from(base)
    layout = error_layout(model)
    truth = apply_errors(model, random_errors(layout, rng, *errors, 0.0))
    contacts, _ = contact_campaign(truth, campaign, rng)
    rows = np.arange(len(contacts.kinds))
    fitted_rows = rows % campaign.touches < fitted
    seen, held = contacts.subset(rows[fitted_rows]), contacts.subset(rows[~fitted_rows])
    result = identify_contacts(ContactProblem(model, seen, layout))
    before = contact_residuals(result, held, "before")["flush"]["rms_m"]
    after = contact_residuals(result, held)["flush"]["rms_m"]
    return result, before, after


def test_few_touches_per_direction_still_calibrate():
    """5 flush touches on each of 3 planes for a 7-joint arm (45 equations): the directions the
    touches see are fitted, and held-out touches land near their noise."""
    campaign = Campaign("flush", 3, 10, 2e-5, 1e-4, (0.01, 0.02, 0.08))
    result, before, after = _flush_fit("panda", "panda_hand_tcp", None, campaign, (1e-3, 1e-3), 5)
    assert after < 0.1 * before and after < 3e-4, (result.n_identifiable, before, after)


def test_a_humanoid_chain_far_from_its_fit_calibrates():
    """TALOS from a sole to a gripper (15 joints), 5 mm / 5 mrad errors, one table touched flush
    25 times with 0.5 mm / 1 mrad noise: the residuals at the nominal are the model's error, and
    judged at them every direction would stay at nominal."""
    campaign = Campaign("flush", 1, 34, 5e-4, 1e-3)
    result, before, after = _flush_fit(
        "talos", "gripper_left_base_link", "left_sole_link", campaign, (5e-3, 5e-3), 25
    )
    seen = result.n_identifiable
    assert seen >= 15 and after < 0.5 * before, (seen, before, after)
    assert result.noise["not_estimated"] == []


def test_a_noise_group_without_redundancy_is_reported(tmp_path, capsys):
    """5 flush touches on each of 3 planes: the Panda's fit spends every distance equation, and
    the command says the distances' noise is not estimated (report and warning)."""
    touches, report = tmp_path / "touches.csv", tmp_path / "report.json"
    common = ["--tool", "panda_hand_tcp"]
    assert main(["simulate", "panda", *common, "--contacts", "flush", "--targets", "3",
                 "--poses", "5", "--marker", "0.01,0.02,0.08", "--seed", "3",
                 "--validation-poses", "10", "--validation-out", str(tmp_path / "held.csv"),
                 "-o", str(touches)]) == 0  # fmt: skip
    assert main(["calibrate", "panda", str(touches), *common, "--report", str(report)]) == 0
    assert json.loads(report.read_text())["noise"]["not_estimated"] == ["position:flush"]
    assert "the noise of position:flush could not be estimated" in capsys.readouterr().err
