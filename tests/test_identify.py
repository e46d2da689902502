import numpy as np
import pinocchio as pin
import pytest
from conftest import arm, dataset, paper_model, perturbed, ur10_with_marker
from test_model import TWO_BRANCHES

from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.exceptions import InvalidValueError, UnknownNameError
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.testing import assert_se3_close


def held_out_poses(result, truth, seed=99, n=100):
    check = dataset(truth, n, seed)
    values = check.values_for(truth.joints)
    index = check.frame_index_for(truth.frames)
    return result.fit.calibrated.frame_placements(values, index), truth.frame_placements(
        values, index
    )


@pytest.mark.parametrize("name", ["ur10", "panda", "tiago_no_hand"])
@pytest.mark.parametrize("offsets", [False, True])
def test_noise_free_rigid_errors_are_fitted_exactly(name, offsets):
    model = arm(name)
    truth, _ = perturbed(model, seed=1)
    result = identify(
        Problem(
            model,
            dataset(truth, 60, seed=2),
            error_layout(model, offsets=offsets),
            known_base=True,
            known_marker=True,
        )
    )
    assert result.convergence.converged
    predicted, expected = held_out_poses(result, truth)
    assert_se3_close(predicted, expected, atol_m=1e-9, atol_rad=1e-9)
    assert result.statistics.after.rms_position_m < 1e-12 < result.statistics.before.rms_position_m


def test_chain_with_a_prismatic_joint_is_fitted_exactly(paper_cases):
    model, _ = paper_model(paper_cases["example2"])  # the paper's SCARA: R, R, R, P, parallel axes
    truth, _ = perturbed(model, seed=4, tool=False)
    result = identify(
        Problem(
            model,
            dataset(truth, 40, seed=5),
            error_layout(model, tool=False),
            known_base=True,
            known_marker=True,
        )
    )
    predicted, expected = held_out_poses(result, truth)
    assert_se3_close(predicted, expected, atol_m=1e-9, atol_rad=1e-9)
    assert (result.fit.n_parameters, result.statistics.n_identifiable) == (24, 18)


@pytest.mark.parametrize("name,r,p", [("ur10", 6, 0), ("panda", 7, 0), ("tiago_no_hand", 7, 1)])
def test_identifiable_count_for_full_poses_is_4r_2p_6(name, r, p):
    model = arm(name)
    truth, _ = perturbed(model, seed=0)
    for offsets in (False, True):
        result = identify(
            Problem(
                model,
                dataset(truth, 50, seed=1),
                error_layout(model, offsets=offsets),
                known_base=True,
                known_marker=True,
            )
        )
        assert result.statistics.n_identifiable == 4 * r + 2 * p + 6
        assert result.fit.n_parameters == (7 if offsets else 6) * (r + p) + 6
        assert (
            len(result.fit.unidentifiable)
            == result.fit.n_parameters - result.statistics.n_identifiable
        )
        assert result.statistics.singular_values.shape == (result.fit.n_parameters,)


def test_position_only_identifiable_counts_and_named_losses():
    off_axis = from_urdf_text(ur10_with_marker(), ["marker"])
    truth, _ = perturbed(off_axis, seed=3)
    data = dataset(truth, 60, seed=4, measure="position")
    result = identify(
        Problem(off_axis, data, error_layout(off_axis), known_base=True, known_marker=True)
    )
    assert result.statistics.n_identifiable == 4 * 6 + 3 == 27
    tool_rotations = {f"marker_joint.r{a}" for a in "xyz"}
    assert tool_rotations <= {name for c in result.fit.unidentifiable for name, _ in c.coefficients}
    predicted, expected = held_out_poses(result, truth)
    assert np.max(np.linalg.norm(predicted[:, :3, 3] - expected[:, :3, 3], axis=1)) < 1e-9

    # tool0 lies on the wrist_3 axis: directions that turn the point about that axis are invisible
    # there. The rank is taken where the fit lands, so a real tool mount off the axis (the truth's
    # tool-block errors) counts like the off-axis marker, and only a truly on-axis point loses them.
    on_axis = arm("ur10")
    truth, _ = perturbed(on_axis, seed=3)
    result_on = identify(
        Problem(
            on_axis,
            dataset(truth, 60, seed=4, measure="position"),
            error_layout(on_axis),
            known_base=True,
            known_marker=True,
        )
    )
    assert result_on.statistics.n_identifiable == 27
    truth_on_axis, _ = perturbed(on_axis, seed=3, tool=False)
    exactly_on = identify(
        Problem(
            on_axis,
            dataset(truth_on_axis, 60, seed=4, measure="position"),
            error_layout(on_axis, tool=False),
            known_base=True,
            known_marker=True,
        )
    )
    texts = [c.text for c in exactly_on.fit.unidentifiable]
    assert (
        exactly_on.statistics.n_identifiable < 4 * 6 + 3
        and len(texts) == 36 - exactly_on.statistics.n_identifiable
    )
    assert any("wrist_3_joint.r" in t for t in texts), texts


def test_several_frames_of_a_tree_at_once():
    model = from_urdf_text(TWO_BRANCHES, ["tip_b", "tip_c"])
    truth, _ = perturbed(model, seed=6)
    data = dataset(truth, 40, seed=7)
    assert set(data.frames) == {"tip_b", "tip_c"}
    result = identify(Problem(model, data, error_layout(model), known_base=True, known_marker=True))
    predicted, expected = held_out_poses(result, truth)
    assert_se3_close(predicted, expected, atol_m=1e-9, atol_rad=1e-9)


def test_iteration_limit_is_reported_not_hidden():
    model = arm("ur10")
    truth, _ = perturbed(model, seed=1, error_m=2e-2, error_rad=2e-2)
    result = identify(
        Problem(
            model,
            dataset(truth, 30, seed=2),
            error_layout(model),
            known_base=True,
            known_marker=True,
        ),
        IdentifyOptions(max_iterations=1),
    )
    assert (
        result.convergence.iterations == 1
        and not result.convergence.converged
        and result.convergence.stop_reason == "reached the iteration limit"
    )
    assert np.all(np.isfinite(result.fit.parameters.values)) and np.all(np.isfinite(result.fit.std))


def test_robust_loss_resists_outliers():
    model = arm("ur10")
    truth, _ = perturbed(model, seed=8)
    clean = dataset(truth, 100, seed=9, noise_m=5e-5, noise_rad=1e-4)
    positions = np.array(clean.positions)
    positions[::10] += 0.01  # every tenth measurement is 10 mm off
    dirty = MeasurementSet(clean.joint_names, clean.joint_values, positions, clean.rotations)
    held_out = dataset(truth, 100, seed=10)
    options = dict(noise_m=5e-5, noise_rad=1e-4)
    plain = evaluate(
        identify(
            Problem(model, dirty, error_layout(model), known_base=True, known_marker=True),
            IdentifyOptions(**options),
        ).fit.calibrated,
        held_out,
    )
    robust_result = identify(
        Problem(model, dirty, error_layout(model), known_base=True, known_marker=True),
        IdentifyOptions(loss="soft_l1", **options),
    )
    robust = evaluate(robust_result.fit.calibrated, held_out)
    assert robust.rms_position_m < 0.2 * plain.rms_position_m
    assert robust.rms_position_m < 1e-4


def test_levenberg_marquardt_reaches_the_same_fit():
    model = arm("panda")
    truth, _ = perturbed(model, seed=2, error_m=5e-3, error_rad=5e-3)
    data = dataset(truth, 40, seed=3)
    result = identify(
        Problem(model, data, error_layout(model), known_base=True, known_marker=True),
        IdentifyOptions(damping="lm"),
    )
    assert result.convergence.converged
    predicted, expected = held_out_poses(result, truth)
    assert_se3_close(predicted, expected, atol_m=1e-9, atol_rad=1e-9)


def test_reported_standard_deviations_match_the_scatter():
    model = arm("ur10")
    truth, _ = perturbed(model, seed=12)
    base = dataset(truth, 100, seed=13)
    layout = error_layout(model)
    exact = truth.frame_placements(base.values_for(model.joints))
    estimates, reported, scales = [], None, []
    rng = np.random.default_rng(14)
    for _ in range(25):
        positions = exact[:, :3, 3] + rng.normal(0, 1e-4, (len(base), 3))
        spins = rng.normal(0, 1e-5, (len(base), 3))
        rotations = np.array([R @ pin.exp3(w) for R, w in zip(exact[:, :3, :3], spins)])
        data = MeasurementSet(base.joint_names, base.joint_values, positions, rotations)
        result = identify(
            Problem(model, data, layout, known_base=True, known_marker=True),
            IdentifyOptions(noise_m=1e-4, noise_rad=1e-5),
        )
        estimates.append(result.fit.parameters.values)
        reported = result.fit.std
        scales.append(result.statistics.sigma_scale)
    spread = np.std(estimates, axis=0)
    identifiable = result.fit.identifiable & (reported > 0)
    assert identifiable.sum() >= 10
    ratio = spread[identifiable] / reported[identifiable]
    assert 0.5 < np.median(ratio) < 1.5
    assert 0.9 < np.mean(scales) < 1.1  # weights equal the true noise -> a-posteriori scale near 1


@pytest.mark.parametrize(
    "options,message",
    [
        (dict(noise_m=0.0), "noise_m = 0.0"),
        (dict(step_tol=2.0), r"step_tol = 2.0; it must be in \[0, 1\)"),
        (dict(max_iterations=0), "max_iterations = 0"),
        (dict(update="exp"), "update = 'exp'"),
        (dict(loss="tukey"), "loss = 'tukey'"),
        (dict(subspace="nominal"), "subspace = 'nominal'"),
        (dict(update="first_order", jacobian="regressor"), "need jacobian='adjoint'"),
    ],
)
def test_bad_options(options, message):
    with pytest.raises(InvalidValueError, match=message):
        IdentifyOptions(**options)


def test_bad_measure_and_missing_joints():
    model = arm("ur10")
    data = dataset(model, 5, seed=0)
    with pytest.raises(InvalidValueError, match="measure 'orientation'"):
        identify(
            Problem(
                model,
                data,
                error_layout(model),
                measure="orientation",
                known_base=True,
                known_marker=True,
            )
        )
    partial = MeasurementSet(
        data.joint_names[:5], data.joint_values[:, :5], data.positions, data.rotations
    )
    with pytest.raises(UnknownNameError, match="wrist_3_joint"):
        identify(Problem(model, partial, error_layout(model), known_base=True, known_marker=True))


def test_unidentifiable_combinations_do_not_depend_on_the_basis_scale():
    """The words for a null space are the same whatever basis of it and whatever units it comes in;
    a term that is exactly free on its own never reads like ``1e+08*b``: the largest coefficient is
    1."""
    from modcal_pin.engine.diagnostics import null_space_combinations

    names = ["a", "b", "c", "d", "e"]
    null = np.array(
        [
            [1e-8, 1.0, 0.0, 0.0, 0.0],  # b is free (a's share is negligible)
            [0.0, 0.0, 1.0, 2.0, 0.0],
        ]
    )  # c + 2 d is free
    rng = np.random.default_rng(0)
    texts = None
    for scale in (1.0, 1e-6, 1e6):
        mixed = rng.normal(size=(2, 2)) @ null * scale
        combinations = null_space_combinations(mixed, names)
        assert all(
            max(abs(c) for _, c in combo.coefficients) == pytest.approx(1.0)
            for combo in combinations
        )
        found = sorted(c.text for c in combinations)
        assert texts is None or found == texts, (scale, found, texts)
        texts = found
    assert texts == ["0.5*c + d", "b"]


@pytest.mark.parametrize(
    "measure,options",
    [
        ("pose", dict(noise_m=5e-5, noise_rad=1e-4)),  # one weight for every pose equation
        ("pose", dict(noise_m=5e-5, noise_rad=1e-4, loss="huber")),  # weights per row
        ("pose", dict(noise_m=5e-5, noise_rad=1e-4, length_unit_m=1e-3)),  # scaled columns
        ("position", dict(noise_m=5e-5)),
    ],
)
def test_position_std_of_the_rows_is_the_prediction_std_at_their_configurations(measure, options):
    """The fit's per-row position std (taken from the last reduction's equations where it kept
    them) against :func:`predicted_position_std`, which makes its own Jacobian."""
    from modcal_pin.planning.prediction import predicted_position_std

    model = arm("ur10")
    truth, _ = perturbed(model, seed=4)
    data = dataset(truth, 3000, seed=4, measure=measure, noise_m=5e-5, noise_rad=1e-4)
    result = identify(
        Problem(model, data, error_layout(model), measure), IdentifyOptions(**options)
    )
    expected = np.linalg.norm(predicted_position_std(result, data.values_for(model.joints)), axis=1)
    assert np.allclose(result.statistics.position_std_m, expected, rtol=1e-6, atol=0.0)
