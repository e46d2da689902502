"""The registration (device frame, markers) is estimated beside the robot and never written into it."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import arm, dataset, perturbed

from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.engine.registration import Observed, Registration, initial_registration
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.output.export import calibrated_origins, export_urdf
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import rotation_angle

NOISE_M = 0.05e-3


def far_frame() -> np.ndarray:
    """T_device_base of a device 0.5 m and 170 degrees away from the robot's root."""
    T = np.eye(4)
    T[:3, :3] = pin.exp3(
        np.radians(170.0) * np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    )
    T[:3, 3] = 0.5 * np.array([0.6, 0.0, -0.8])
    return T


def largest_move(model, result):
    new = calibrated_origins(model, result.fit.calibrated, result.fit.layout)
    old = calibrated_origins(model, model, result.fit.layout)
    return (
        max(np.linalg.norm(new[j][:3, 3] - old[j][:3, 3]) for j in new),
        max(float(rotation_angle(old[j][:3, :3].T @ new[j][:3, :3])) for j in new),
    )


def simulated(name, n=60, seed=0, measure="position"):
    model = arm(name)
    truth, _ = perturbed(model, seed=seed)
    return (
        model,
        truth,
        dataset(truth, n, seed + 100, measure=measure, noise_m=NOISE_M, noise_rad=1e-4),
    )


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_the_same_urdf_from_any_device_frame(name):
    model, truth, data = simulated(name)
    G = far_frame()
    layout = error_layout(model, tool=False)
    options = IdentifyOptions(noise_m=NOISE_M)
    near = identify(Problem(model, data, layout), options)
    far = identify(Problem(model, data.transformed(G), layout), options)
    q = random_configurations(model, 100, np.random.default_rng(7))
    gap = np.linalg.norm(
        near.fit.calibrated.frame_placements(q)[:, :3, 3]
        - far.fit.calibrated.frame_placements(q)[:, :3, 3],
        axis=1,
    )
    assert gap.max() < 1e-6
    assert np.allclose(far.registration.fitted.base, G @ near.registration.fitted.base, atol=1e-6)
    assert np.allclose(far.registration.fitted.markers, near.registration.fitted.markers, atol=1e-6)
    assert far.statistics.after.rms_position_m == pytest.approx(
        near.statistics.after.rms_position_m, rel=1e-6
    )
    assert far.statistics.n_identifiable == near.statistics.n_identifiable
    for result in (near, far):
        move_m, move_rad = largest_move(model, result)
        assert move_m < 5e-3 and move_rad < 10e-3, (move_m, move_rad)
        assert (
            result.statistics.before_raw.rms_position_m
            >= result.statistics.before.rms_position_m
            > 10 * result.statistics.after.rms_position_m
        )
    assert (
        far.statistics.before_raw.rms_position_m > 0.1
    )  # the raw device frame says nothing about the robot


def test_closed_form_registration_recovers_frame_and_markers():
    model = arm("ur10", ["tool0"])
    values = random_configurations(model, 30, np.random.default_rng(1))
    poses = model.frame_placements(values)
    marker = np.eye(4)
    marker[:3, :3] = pin.exp3(np.array([0.2, -0.1, 0.4]))
    marker[:3, 3] = [0.03, -0.05, 0.08]
    G = far_frame()
    measured = G @ poses @ marker
    index = np.zeros(len(values), int)
    observed = Observed(measured[:, :3, 3], measured[:, :3, :3], ("tool0",), index)
    start = initial_registration(poses, observed, base=True, markers=True)
    assert np.allclose(start.base, G, atol=1e-9) and np.allclose(
        start.markers[0], marker, atol=1e-9
    )
    observed = Observed(measured[:, :3, 3], None, ("tool0",), index)
    points_only = initial_registration(poses, observed, base=True, markers=True)
    assert np.allclose(points_only.base, G, atol=1e-9)
    assert np.allclose(points_only.markers[0][:3, 3], marker[:3, 3], atol=1e-9)
    assert np.array_equal(points_only.markers[0][:3, :3], np.eye(3))


def test_known_base_calibrates_the_first_joints_and_known_marker_the_tool_mount():
    model, truth, data = simulated("ur10", measure="pose")
    result = identify(
        Problem(model, data, error_layout(model), known_base=True, known_marker=True),
        IdentifyOptions(noise_m=NOISE_M, noise_rad=1e-4),
    )
    assert not result.statistics.full_layout.is_registration.any()
    assert np.array_equal(result.registration.fitted.base, np.eye(4))
    q = random_configurations(model, 50, np.random.default_rng(2))
    gap = np.linalg.norm(
        result.fit.calibrated.frame_placements(q)[:, :3, 3] - truth.frame_placements(q)[:, :3, 3],
        axis=1,
    )
    assert gap.max() < 2e-4


def test_calibrating_the_calibrated_urdf_again_changes_nothing():
    model, truth, data = simulated("ur10")
    held_out = dataset(truth, 100, 5, measure="position", noise_m=NOISE_M)
    options = IdentifyOptions(noise_m=NOISE_M)
    first = identify(Problem(model, data, error_layout(model, tool=False)), options)
    again_model = from_urdf_text(
        export_urdf(model, first.fit.calibrated, first.fit.layout), model.frames
    )
    again = identify(Problem(again_model, data, error_layout(again_model, tool=False)), options)
    q = random_configurations(model, 100, np.random.default_rng(3))
    gap = np.linalg.norm(
        first.fit.calibrated.frame_placements(q)[:, :3, 3]
        - again.fit.calibrated.frame_placements(q)[:, :3, 3],
        axis=1,
    )
    assert gap.max() < 1e-6 and again.statistics.n_identifiable == first.statistics.n_identifiable
    one = evaluate(
        first.fit.calibrated, held_out, registration=first.registration.fitted
    ).rms_position_m
    two = evaluate(
        again.fit.calibrated, held_out, registration=again.registration.fitted
    ).rms_position_m
    assert abs(two - one) < 0.01 * one


def test_several_markers_on_one_frame_each_get_an_offset():
    model = arm("ur10", ["tool0"])
    truth, _ = perturbed(model, seed=4)
    values = random_configurations(model, 40, np.random.default_rng(5))
    offsets = [
        np.array([0.05, 0.0, 0.02]),
        np.array([-0.03, 0.04, 0.0]),
        np.array([0.0, -0.06, 0.05]),
    ]
    G = far_frame()
    poses = truth.frame_placements(values)
    rows = [(G @ T)[:3, :3] @ m + (G @ T)[:3, 3] for T in poses for m in offsets]
    from modcal_pin.measurements.measurement_set import MeasurementSet

    data = MeasurementSet(
        model.joints,
        np.repeat(values, 3, axis=0),
        np.array(rows),
        None,
        (),
        tuple(str(k + 1) for _ in values for k in range(3)),
    )
    result = identify(
        Problem(model, data, error_layout(model, tool=False)),
        IdentifyOptions(noise_m=NOISE_M, prior=False),
    )
    assert result.registration.fitted.keys == ("tool0:1", "tool0:2", "tool0:3")
    assert result.statistics.after.rms_position_m < 1e-9
    # the markers are found in the calibrated tool frame (which may turn against the true one):
    # the distances between them are exact
    found = result.registration.fitted.markers[:, :3, 3]
    distances = lambda p: np.linalg.norm(p[:, None] - p[None], axis=2)  # noqa: E731
    assert np.allclose(distances(found), distances(np.array(offsets)), atol=1e-6)
    assert isinstance(result.registration.fitted, Registration) and set(
        result.registration.fitted.as_dict()["markers"]
    ) == set(result.registration.fitted.keys)


@pytest.mark.slow
def test_predicted_sigmas_are_honest():
    """Over 200 simulated repetitions the calibrated prediction's error, divided by its predicted
    standard deviation, has unit variance (within 15 %)."""
    from modcal_pin.planning.prediction import predicted_position_std

    model = arm("ur10")
    truth, _ = perturbed(model, seed=9)
    rng = np.random.default_rng(10)
    values = random_configurations(model, 40, rng)
    exact = truth.frame_placements(values)[:, :3, 3]
    probe = random_configurations(model, 8, rng)
    expected = truth.frame_placements(probe)[:, :3, 3]
    layout = error_layout(model, tool=False)
    from modcal_pin.measurements.measurement_set import MeasurementSet

    ratios = []
    for _ in range(200):
        data = MeasurementSet(model.joints, values, exact + rng.normal(0, NOISE_M, exact.shape))
        result = identify(Problem(model, data, layout), IdentifyOptions(noise_m=NOISE_M))
        predicted = result.registration.fitted.predict(
            result.fit.calibrated.frame_placements(probe), np.zeros(len(probe), int)
        )
        std = predicted_position_std(result, probe)
        ratios.append((predicted[:, :3, 3] - expected) / std)
    variance = np.var(np.array(ratios))
    assert 0.85 < variance < 1.15, variance
