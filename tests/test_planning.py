"""Planning a calibration: observability indices, the experiment design, pose selection and the
predicted accuracy, checked against direct computations and against simulated calibrations."""

import numpy as np
import pytest
from conftest import arm

from modcal_pin import (
    IdentifyOptions,
    Problem,
    apply_errors,
    error_layout,
    identify,
    random_errors,
    simulate_measurements,
)
from modcal_pin.engine.observability import indices, schur_eigenvalues
from modcal_pin.engine.subspace import registration_first
from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.measurements.configuration_files import configurations_text, read_configurations
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.candidates import Workspace, draw_candidates
from modcal_pin.planning.design import Experiment, ExperimentDesign, information
from modcal_pin.planning.plans import PlanOptions, plan_poses, score_poses
from modcal_pin.planning.pose_selection import Selector

NOISE_M, NOISE_RAD = 5e-5, 1e-4


def test_indices_by_hand():
    o = indices([1.0, 4.0, 2.0], n_poses=4)
    assert (
        o.O1 == pytest.approx(2.0 / 2.0)
        and o.O2 == pytest.approx(0.25)
        and o.O3 == pytest.approx(1.0)
    )
    assert (
        o.O4 == pytest.approx(0.25)
        and o.O5 == pytest.approx(1 / 1.75)
        and o.D == pytest.approx(2 * np.log(8))
    )
    short = indices([4.0, 2.0], n_poses=4, expected_rank=3)
    assert (short.O1, short.O3, short.D, short.rank) == (0.0, 0.0, -np.inf, 2)
    assert short.as_dict()["D"] is None and short.as_dict()["expected_rank"] == 3
    with pytest.raises(InvalidValueError, match="criterion 'O6'"):
        o.value("O6")


def test_schur_complement_is_the_projected_regressor():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(60, 9))
    registration = np.zeros(9, bool)
    registration[:3] = True
    sub = registration_first(A, registration, np.ones(9, bool), 1e-12)
    # coordinates with the registration first: the Schur complement's eigenvalues are the squared
    # singular values of the robot columns with the registration's range projected out
    lam = np.sort(schur_eigenvalues(A.T @ A, 3))[::-1]
    assert np.allclose(np.sqrt(lam), sub.robot_singular_values, rtol=1e-10)


@pytest.fixture(scope="module")
def ur10():
    model = arm("ur10")
    return model, error_layout(model, tool=True)


def test_design_indices_are_the_calibrations_at_the_nominal_robot(ur10):
    """Two code paths, one number: the design's indices of a set against those identify reports
    when it calibrates noise-free measurements of the nominal robot at the same configurations."""
    model, layout = ur10
    rng = np.random.default_rng(2)
    values = random_configurations(model, 40, rng)
    for known in (True, False):
        design = ExperimentDesign(
            model,
            layout if known else error_layout(model, tool=False),
            values,
            Experiment(
                measure="pose",
                noise_m=NOISE_M,
                noise_rad=NOISE_RAD,
                known_base=known,
                known_marker=known,
            ),
            typical_error=0.0,
        )
        data = simulate_measurements(model, values, rng, "pose")
        result = identify(
            Problem(
                model,
                data,
                layout if known else error_layout(model, tool=False),
                known_base=known,
                known_marker=known,
            ),
            IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD, max_std=0.0),
        )
        ours, theirs = design.observability(design.rows(values)), result.statistics.observability
        assert ours.rank == theirs.rank == design.robot_dimension
        for name in ("O1", "O2", "O3", "O4", "O5", "D"):
            assert ours.value(name) == pytest.approx(theirs.value(name), rel=1e-6), name


def test_information_adds_up_over_subsets(ur10):
    model, layout = ur10
    values = random_configurations(model, 30, np.random.default_rng(3))
    design = ExperimentDesign(
        model, layout, values, Experiment(measure="position", known_base=True, known_marker=True)
    )
    candidate_rows = design.rows(values)
    assert candidate_rows.shape == (30, 3, design.dimension)
    total, parts = (
        information(candidate_rows),
        information(candidate_rows[:10]) + information(candidate_rows[10:]),
    )
    assert np.abs(total - parts).max() < 1e-12 * np.abs(total).max()
    # one row at a time is the same as all at once
    assert np.allclose(design.rows(values[4:5])[0], candidate_rows[4])


def test_selection_gains_are_the_exact_changes(ur10):
    """The determinant-lemma and Woodbury gains against recomputed criteria."""
    model, layout = ur10
    rng = np.random.default_rng(4)
    pool = random_configurations(model, 300, rng)
    design = ExperimentDesign(
        model, error_layout(model, tool=False), pool, Experiment(measure="pose")
    )  # registration estimated
    candidate_rows, W = (
        design.rows(pool),
        design.prediction_weights(random_configurations(model, 200, rng))[0],
    )
    selector = Selector(candidate_rows, design.n_registration, "I", W)
    M = selector.information(range(12))
    d_gain, i_gain = selector.gains(M, "D"), selector.gains(M, "I")
    a = design.n_registration
    for c in (20, 150, 299):
        M_c = M + candidate_rows[c].T @ candidate_rows[c]
        logdet = np.linalg.slogdet(M_c)[1] - np.linalg.slogdet(M_c[:a, :a])[1]
        assert d_gain[c] == pytest.approx(
            logdet - (np.linalg.slogdet(M)[1] - np.linalg.slogdet(M[:a, :a])[1]), rel=1e-6
        )
        exact = np.trace(W @ np.linalg.inv(M)) - np.trace(W @ np.linalg.inv(M_c))
        assert i_gain[c] == pytest.approx(exact, rel=1e-6)


@pytest.mark.parametrize("criterion", ["D", "I", "O1", "O2", "O3", "O4", "O5"])
def test_selected_sets_beat_random_ones_on_their_criterion(ur10, criterion):
    model, layout = ur10
    rng = np.random.default_rng(5)
    pool = random_configurations(model, 400, rng)
    design = ExperimentDesign(
        model, layout, pool, Experiment(measure="position", known_base=True, known_marker=True)
    )
    candidate_rows, W = (
        design.rows(pool),
        design.prediction_weights(random_configurations(model, 300, rng)),
    )
    selector = Selector(candidate_rows, design.n_registration, criterion, W[0])
    selection = selector.select(15)
    assert len(set(selection.chosen.tolist())) == 15
    greedy_score = float(selector.scores(selector.information(selector.greedy(15))))
    chosen_score = float(selector.scores(selector.information(selection.chosen)))
    assert chosen_score >= greedy_score - 1e-12 * abs(greedy_score)  # exchanges never lose
    random_scores = selector.scores(
        np.stack([selector.information(rng.choice(400, 15, replace=False)) for _ in range(30)])
    )
    assert chosen_score > random_scores.max()
    if criterion == "I":
        chosen = design.predicted_accuracy(candidate_rows[selection.chosen], W).model_rms_position_m
        typical = np.median(
            [
                design.predicted_accuracy(
                    candidate_rows[rng.choice(400, 15, replace=False)], W
                ).model_rms_position_m
                for _ in range(30)
            ]
        )
        assert chosen < 0.85 * typical


def test_predicted_accuracy_is_what_calibration_achieves(ur10):
    """Over simulated calibrations at one set of 30 configurations: the mean achieved model error
    (calibrated FK against the truth) and held-out RMS against their predictions."""
    model, layout = ur10
    rng = np.random.default_rng(6)
    values, test = random_configurations(model, 30, rng), random_configurations(model, 300, rng)
    design = ExperimentDesign(
        model,
        layout,
        values,
        Experiment(
            measure="position",
            noise_m=NOISE_M,
            noise_rad=NOISE_RAD,
            known_base=True,
            known_marker=True,
        ),
    )
    predicted = design.predicted_accuracy(design.rows(values), design.prediction_weights(test))
    model_errors, held_out = [], []
    for _ in range(8):
        truth = apply_errors(model, random_errors(layout, rng, 1e-3, 1e-3))
        data = simulate_measurements(truth, values, rng, "position", NOISE_M)
        result = identify(
            Problem(model, data, layout, known_base=True, known_marker=True),
            IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD),
        )
        error = (
            result.fit.calibrated.frame_placements(test)[:, :3, 3]
            - truth.frame_placements(test)[:, :3, 3]
        )
        model_errors.append(np.mean(np.sum(error**2, axis=1)))
        noise = rng.normal(0.0, NOISE_M, error.shape)
        held_out.append(np.mean(np.sum((error + noise) ** 2, axis=1)))
    assert 0.7 < np.sqrt(np.mean(model_errors)) / predicted.model_rms_position_m < 1.4
    assert 0.85 < np.sqrt(np.mean(held_out)) / predicted.heldout_rms_position_m < 1.15
    assert predicted.model_rms_orientation_rad is None


def test_a_set_that_misses_a_direction_predicts_nothing(ur10):
    model, layout = ur10
    values = random_configurations(model, 200, np.random.default_rng(7))
    design = ExperimentDesign(
        model, layout, values, Experiment(measure="position", known_base=True, known_marker=True)
    )
    few = design.rows(values[:5])  # 15 equations for more directions
    predicted = design.predicted_accuracy(few, design.prediction_weights(values))
    assert predicted.model_rms_position_m is None and predicted.unidentified > 0
    assert design.observability(few).O3 == 0.0


def test_plan_keeps_poses_and_honours_the_workspace(ur10):
    model, layout = ur10
    rng = np.random.default_rng(8)
    joint = model.joints[1]
    box = (-0.6, 0.6, -0.6, 0.6, 0.0, 1.2)
    workspace = Workspace({joint: (-2.0, -1.0)}, box)
    kept = draw_candidates(model, 10, rng, workspace)
    plan = plan_poses(
        model,
        layout,
        8,
        rng,
        Experiment(measure="position", known_base=True, known_marker=True),
        PlanOptions(n_candidates=300, workspace=workspace, keep=kept, table=(5,)),
    )
    assert plan.values.shape == (8, model.n_joints) and plan.n_kept == 10
    assert np.all((plan.values[:, 1] >= -2.0) & (plan.values[:, 1] <= -1.0))
    assert workspace.contains(model, plan.values).all()
    assert plan.chosen.observability.n_poses == 18 and set(plan.table) == {5}
    alone = score_poses(
        model, layout, kept, rng, Experiment(measure="position", known_base=True, known_marker=True)
    )
    assert plan.chosen.observability.D > alone.figures.observability.D


def test_workspace_errors(ur10):
    model, _ = ur10
    rng = np.random.default_rng(9)
    with pytest.raises(UnknownNameError, match="'elbow'.*chain joints"):
        Workspace({"elbow": (0.0, 1.0)}).limits(model)
    with pytest.raises(InvalidValueError, match="LOW < HIGH"):
        Workspace({"elbow_joint": (1.0, 0.0)}).limits(model)
    with pytest.raises(InvalidValueError, match="leaves the joint's limits"):
        Workspace({"elbow_joint": (0.0, 9.0)}).limits(model)
    with pytest.raises(InvalidValueError, match="each minimum below its maximum"):
        Workspace(box=(0, 1, 0, 1, 1, 0))
    with pytest.raises(InvalidValueError, match="widen the box"):
        draw_candidates(model, 10, rng, Workspace(box=(5, 6, 5, 6, 5, 6)))


def test_configuration_files_round_trip_and_errors(tmp_path, ur10):
    model, _ = ur10
    values = random_configurations(model, 5, np.random.default_rng(10))
    path = tmp_path / "poses.csv"
    path.write_text(configurations_text(model.joints, values))
    assert np.array_equal(read_configurations(path, model), values)
    bad = tmp_path / "bad.csv"
    for text, message in (
        ("", "empty"),
        (",".join(model.joints) + "\n", "no configurations"),
        ("a,b\n1,2\n", "no column for joint"),
        (
            ",".join(model.joints) + "\n" + ",".join(["0"] * 5 + ["x"]) + "\n",
            "row 1, column 'wrist_3_joint': 'x' is not a number",
        ),
        (",".join(model.joints) + "\n" + ",".join(["0"] * 5 + ["nan"]) + "\n", "not a finite"),
        (",".join(model.joints) + "\n" + ",".join(["0"] * 5) + "\n", "row 1 has 5 fields"),
    ):
        bad.write_text(text)
        with pytest.raises(ModcalError, match=message) as err:
            read_configurations(bad, model)
        assert str(bad) in str(err.value)
