"""Weights from the data: noise levels estimated per group by variance components."""

import numpy as np
import pytest
from conftest import arm, dataset, perturbed

from modcal_pin import IdentifyOptions, Problem, evaluate, identify, predicted_position_std
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.noise_groups import noise_groups
from modcal_pin.engine.variance_components import NOISE_FLOOR, variance_factors
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.measurements.probe import random_configurations


def test_position_and_orientation_noise_are_estimated_from_the_residuals():
    model = arm("ur10")
    truth, layout = perturbed(model, seed=1)
    data = dataset(truth, 150, seed=2, noise_m=2e-4, noise_rad=5e-4)
    result = identify(Problem(model, data, layout, known_base=True, known_marker=True))
    estimated = result.statistics.noise["estimated"]
    assert estimated["position"] == pytest.approx(2e-4, rel=0.1)
    assert estimated["orientation"] == pytest.approx(5e-4, rel=0.1)
    assert result.statistics.noise["given"] == {} and result.statistics.noise["rounds"] >= 1
    assert result.statistics.sigma_scale == pytest.approx(
        1.0, abs=0.03
    )  # the normalised cost is one


def test_each_marker_gets_its_own_noise():
    model = arm("ur10", ["tool0"])
    truth, _ = perturbed(model, seed=4)
    rng = np.random.default_rng(5)
    values = random_configurations(model, 80, rng)
    offsets, noise = [np.array([0.05, 0.0, 0.02]), np.array([-0.03, 0.04, 0.0])], [1e-4, 1e-3]
    poses = truth.frame_placements(values)
    rows = [
        T[:3, :3] @ m + T[:3, 3] + rng.normal(0, s, 3)
        for T in poses
        for m, s in zip(offsets, noise)
    ]
    data = MeasurementSet(
        model.joints,
        np.repeat(values, 2, axis=0),
        np.array(rows),
        None,
        (),
        tuple(str(k + 1) for _ in values for k in range(2)),
    )
    result = identify(Problem(model, data, error_layout(model, tool=False), known_base=True))
    estimated = result.statistics.noise["estimated"]
    assert estimated["position:tool0:1"] == pytest.approx(1e-4, rel=0.2)
    assert estimated["position:tool0:2"] == pytest.approx(1e-3, rel=0.15)
    # weighting each marker by its own noise beats one weight for both on held-out data
    one = identify(
        Problem(model, data, error_layout(model, tool=False), known_base=True),
        IdentifyOptions(noise_m=5e-4),
    )
    q = random_configurations(model, 200, rng)
    truth_points = truth.frame_placements(q)[:, :3, 3]
    for r in (result, one):
        assert np.isfinite(r.statistics.after.rms_position_m)

    def err(r):
        held_out = r.fit.calibrated.frame_placements(q)[:, :3, 3] - truth_points
        return np.sqrt(np.mean(np.sum(held_out**2, 1)))

    assert err(result) < err(one)


def test_given_noise_is_not_estimated_and_noise_free_data_stop_at_the_floor():
    model = arm("ur10")
    truth, layout = perturbed(model, seed=1)
    data = dataset(truth, 40, seed=2, noise_m=1e-4, noise_rad=1e-3)
    given = identify(
        Problem(model, data, layout, known_base=True, known_marker=True),
        IdentifyOptions(noise_m=1e-4),
    )
    assert set(given.statistics.noise["estimated"]) == {"orientation"} and given.statistics.noise[
        "given"
    ] == {"position": 1e-4}
    clean = identify(
        Problem(model, dataset(truth, 40, seed=2), layout, known_base=True, known_marker=True),
        IdentifyOptions(prior=False),
    )
    assert (
        clean.convergence.converged
        and min(clean.statistics.noise["estimated"].values()) >= NOISE_FLOOR * 0.999
    )


def test_variance_factors_of_a_linear_model_match_the_redundancy():
    """A linear model y = A x + e: the factor is |r|^2 / (m - n) when there is one group."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(60, 4))
    y = A @ rng.normal(size=4) + rng.normal(0, 0.3, 60)
    x = np.linalg.lstsq(A, y, rcond=None)[0]
    r = (y - A @ x).reshape(20, 3)
    groups = noise_groups(np.zeros(20, int), ("p",), 3, True, False)
    blocks = [(slice(0, 20), A.reshape(20, 3, 4).transpose(2, 1, 0))]
    factor = variance_factors(groups, r, iter(blocks), np.eye(4), None)
    assert factor[0] == pytest.approx(np.sum(r**2) / (60 - 4))


def test_a_group_whose_equations_the_fit_spends_has_no_factor():
    """Point 0's single row (3 equations) is the only one its 3 own parameters touch: the fit
    spends them all, nothing tells its noise, and its factor is NaN; point 1's is estimated."""
    rng = np.random.default_rng(1)
    J = np.zeros((20, 3, 4))  # rows, components, parameters
    J[0, :, :3] = rng.normal(size=(3, 3))
    J[1:, :, 3] = rng.normal(size=(19, 3))
    A = J.reshape(60, 4)
    y = A @ rng.normal(size=4) + rng.normal(0, 0.3, 60)
    r = (y - A @ np.linalg.lstsq(A, y, rcond=None)[0]).reshape(20, 3)
    groups = noise_groups(np.r_[0, np.ones(19, int)], ("a", "b"), 3, True, False)
    blocks = [(slice(0, 20), J.transpose(2, 1, 0))]
    factors = variance_factors(groups, r, iter(blocks), np.eye(4), None)
    assert np.isnan(factors[0])
    assert factors[1] == pytest.approx(np.sum(r[1:] ** 2) / (57 - 1))


def test_predicted_accuracy_holds_out_of_model_with_estimated_noise():
    """Gravity-like sag the model cannot hold (joint 2 and 3 bend by 2 mrad * cos of the arm's
    angle) and an unknown device frame: the predicted held-out error (model std and the noise,
    both from the fit) understates the achieved one by no more than 2x."""
    model = arm("ur10")
    truth, layout = perturbed(model, seed=8)
    rng = np.random.default_rng(3)

    def sagged(values):
        bent = values.copy()
        bent[:, 1] -= 2e-3 * np.cos(values[:, 1])
        bent[:, 2] -= 1e-3 * np.cos(values[:, 1] + values[:, 2])
        return bent

    G = np.eye(4)
    G[:3, 3] = [1.5, -0.4, 0.3]
    fit_q, held_q = random_configurations(model, 60, rng), random_configurations(model, 100, rng)

    def measure(q):
        T = truth.frame_placements(sagged(q))
        return MeasurementSet(model.joints, q, (G @ T)[:, :3, 3] + rng.normal(0, 5e-5, (len(q), 3)))

    fit, held_out = measure(fit_q), measure(held_q)
    result = identify(Problem(model, fit, error_layout(model, tool=False), measure="position"))
    achieved = evaluate(
        result.fit.calibrated, held_out, registration=result.registration.fitted
    ).rms_position_m
    noise = result.statistics.noise["estimated"]["position"]
    model_std2 = np.mean(np.sum(predicted_position_std(result, held_q) ** 2, axis=1))
    predicted = float(np.sqrt(model_std2 + 3 * noise**2))
    assert achieved <= 2 * predicted
    stated = identify(
        Problem(model, fit, error_layout(model, tool=False), measure="position"),
        IdentifyOptions(noise_m=5e-5),
    )
    stated_std2 = np.mean(np.sum(predicted_position_std(stated, held_q) ** 2, axis=1))
    assert achieved > 2 * float(
        np.sqrt(stated_std2 + 3 * 5e-5**2)
    )  # the stated noise would understate it
