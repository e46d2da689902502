"""Tolerances as a prior: its rows' Jacobian, what it keeps near the nominal, what it costs, its
file."""

import numpy as np
import pytest
from conftest import arm, dataset, perturbed

from modcal_pin import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.engine.error_geometry import ErrorGeometry, apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.priors import (
    Prior,
    ToleranceRule,
    Tolerances,
    read_tolerances,
    tolerances_from_mapping,
)
from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.output.origin_changes import origin_changes
from modcal_pin.output.report import report_dict
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.spatial import exp6, relative


def test_prior_rows_are_the_derivative_of_the_parameters_under_a_composed_step():
    model = arm("ur10")
    layout = error_layout(model, offsets=True)
    geometry = ErrorGeometry(model, layout)
    rng = np.random.default_rng(0)
    params = random_errors(
        layout, rng, 0.02, 0.05, 0.05
    )  # far from zero: Jlog6 is not the identity there
    T, off = geometry.transforms(params), geometry.offsets(params)
    scale = np.where(layout.is_length, 1e-3, 1.0)
    prior = Prior(layout, Tolerances(2e-3, 1e-2).std(layout), scale)
    rel = np.array([relative(T0, Tk) for T0, Tk in zip(geometry.nominal_transforms, T)])
    A, y = prior.equations(geometry.parameters(T, off).values, rel)
    assert np.allclose(y, -params.values / Tolerances(2e-3, 1e-2).std(layout))
    h = 1e-7
    for j in rng.choice(layout.size, 12, replace=False):
        step = np.zeros(layout.size)
        step[j] = h
        T2, off2 = T.copy(), off.copy()
        for k, (b, sl) in enumerate(zip(layout.blocks, layout.slices)):
            T2[k] = T[k] @ exp6(b.twist(step[sl] * scale[sl]))
            if b.offset:
                off2[k] += step[sl][-1] * scale[sl][-1]
        y2 = -geometry.parameters(T2, off2).values / Tolerances(2e-3, 1e-2).std(layout)
        assert np.allclose((y - y2) / h, A[:, j], atol=1e-5 * max(1.0, np.abs(A[:, j]).max()))


def _near_singular_wrist(n=40, seed=3):
    """UR10 data with wrist_2 at its singularity in every pose: wrist_1 and wrist_3 barely told
    apart."""
    model = arm("ur10")
    truth, _ = perturbed(model, seed=5)
    rng = np.random.default_rng(seed)
    values = random_configurations(model, n, rng)
    values[:, 4] = rng.normal(0, 1e-4, n)
    data = simulate_measurements(truth, values, rng, "pose", 5e-5, 1e-4)
    return model, data


def test_a_weak_direction_stays_near_the_nominal_with_the_prior():
    model, data = _near_singular_wrist()
    layout = error_layout(model)
    loose = identify(
        Problem(model, data, layout, known_base=True, known_marker=True),
        IdentifyOptions(prior=False, max_std=0),
    )
    held = identify(
        Problem(model, data, layout, known_base=True, known_marker=True), IdentifyOptions(max_std=0)
    )
    largest = lambda r: max(c.translation_m for c in origin_changes(r))  # noqa: E731
    assert largest(loose) > 0.02  # plain least squares writes a weak direction as centimetres
    assert largest(held) < 3 * 5e-3  # the prior keeps it within a few tolerances
    assert held.statistics.after.rms_position_m < 1.05 * loose.statistics.after.rms_position_m


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_the_default_prior_costs_at_most_two_percent_of_held_out_accuracy(name):
    model = arm(name)
    truth, layout = perturbed(model, seed=21, error_m=3e-3, error_rad=3e-3, offset_rad=3e-3)
    data = dataset(truth, 60, seed=1, noise_m=5e-5, noise_rad=1e-4)
    held_out = dataset(truth, 100, seed=2, noise_m=5e-5, noise_rad=1e-4)
    figures = {}
    for prior in (True, False):
        result = identify(
            Problem(model, data, layout, known_base=True, known_marker=True),
            IdentifyOptions(prior=prior),
        )
        figures[prior] = evaluate(result.fit.calibrated, held_out).rms_position_m
    assert figures[True] <= 1.02 * figures[False]


def test_exact_recovery_from_noise_free_data_without_the_prior():
    model = arm("ur10")
    truth, layout = perturbed(model, seed=2, error_m=3e-3, error_rad=3e-3)
    result = identify(
        Problem(model, dataset(truth, 30, seed=4), layout, known_base=True, known_marker=True),
        IdentifyOptions(prior=False),
    )
    q = random_configurations(model, 50, np.random.default_rng(9))
    gap = np.linalg.norm(
        result.fit.calibrated.frame_placements(q)[:, :3, 3] - truth.frame_placements(q)[:, :3, 3],
        axis=1,
    )
    assert gap.max() < 1e-9


def test_the_report_states_the_prior_and_its_share_of_the_cost():
    model = arm("ur10")
    truth, layout = perturbed(model, seed=3)
    result = identify(
        Problem(
            model,
            dataset(truth, 40, seed=5, noise_m=5e-5, noise_rad=1e-4),
            layout,
            known_base=True,
            known_marker=True,
        ),
        IdentifyOptions(tolerances=Tolerances(1e-3, 2e-3)),
    )
    report = report_dict(result)
    assert report["prior"]["used"] and report["prior"]["tolerances"]["tolerance_m"] == 1e-3
    shares = report["prior"]["cost"]
    assert shares["prior"] > 0 and shares["data"] > 0
    assert report["prior"]["prior_share"] == pytest.approx(
        shares["prior"] / (shares["prior"] + shares["data"])
    )
    lengths = [p for p in report["parameters"] if p["unit"] == "m"]
    assert {p["tolerance"] for p in lengths} == {1e-3}
    without = identify(
        Problem(
            model,
            dataset(truth, 40, seed=5, noise_m=5e-5, noise_rad=1e-4),
            layout,
            known_base=True,
            known_marker=True,
        ),
        IdentifyOptions(prior=False),
    )
    assert (
        report_dict(without)["prior"]["used"] is False
        and without.statistics.cost_shares["prior"] == 0.0
    )


def test_per_joint_tolerances_first_match_wins_and_reach_the_fit(tmp_path):
    model = arm("ur10")
    layout = error_layout(model)
    path = tmp_path / "tol.yaml"
    path.write_text(
        "default: {mm: 2}\njoints:\n  wrist_*: {mm: 0.5, mrad: 1}\n  '*_joint': {mrad: 7}\n"
    )
    tolerances = read_tolerances(path)
    assert tolerances.of_joint("wrist_1_joint") == (0.5e-3, 1e-3)
    assert tolerances.of_joint("elbow_joint") == (2e-3, 7e-3)
    std = tolerances.std(layout)
    assert (
        std[layout.index("wrist_2_joint.dx")] == 0.5e-3
        and std[layout.index("shoulder_pan_joint.rz")] == 7e-3
    )
    truth = apply_errors(model, random_errors(layout, np.random.default_rng(1), 5e-3, 5e-3, 0))
    data = dataset(truth, 12, seed=3, measure="position", noise_m=5e-5)
    tight = identify(
        Problem(model, data, layout, known_base=True, known_marker=True),
        IdentifyOptions(tolerances=Tolerances(1e-5, 1e-5)),
    )
    assert (
        np.abs(tight.fit.parameters.values).max() < 1e-4
    )  # a 10 um tolerance holds every joint at nominal


@pytest.mark.parametrize(
    "document, message",
    [
        ({"default": {"mm": 0}}, "> 0"),
        ({"default": {"mm": -1, "mrad": 1}}, "> 0"),
        ({"joints": {"arm_*": {"cm": 1}}}, "'mm' and/or 'mrad'"),
        ({"joint": {}}, "'default' and/or 'joints'"),
        ({"joints": {"a": {"mrad": float("nan")}}}, "finite"),
    ],
)
def test_bad_tolerances_are_refused_by_value(document, message):
    with pytest.raises(InvalidValueError, match=message):
        tolerances_from_mapping(document)


def test_an_unknown_joint_pattern_is_refused_before_any_work():
    model = arm("ur10")
    truth, layout = perturbed(model, seed=3)
    options = IdentifyOptions(tolerances=Tolerances(rules=(ToleranceRule("arm_left_*", 1e-3),)))
    with pytest.raises(UnknownNameError, match="'arm_left_\\*' matches none"):
        identify(
            Problem(model, dataset(truth, 30, seed=5), layout, known_base=True, known_marker=True),
            options,
        )
    with pytest.raises(InvalidValueError, match="tolerance_m"):
        Tolerances(tolerance_m=0.0)
    with pytest.raises(ModcalError, match="cannot read"):
        read_tolerances("/nonexistent/tolerances.yaml")
