"""Held-out accuracy against the noise floor (FIGAROH's UR10 setup: example-robot-data UR10,
1 mm / 1 mrad placement errors, 1 mrad joint offsets, 0.05 mm / 0.1 mrad noise, 100 calibration
and 100 held-out poses), and how the fit degrades when the data hold more than the model."""

import numpy as np
import pytest
from conftest import arm, dataset, perturbed

from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import simulate_measurements

NOISE_M, NOISE_RAD = 0.05e-3, 0.1e-3


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("offsets", [False, True])
def test_ur10_held_out_error_reaches_the_noise_floor(seed, offsets):
    model = arm("ur10")
    truth, _ = perturbed(model, seed=seed, error_m=1e-3, error_rad=1e-3, offset_rad=1e-3)
    calibration = dataset(truth, 100, seed=100 + seed, noise_m=NOISE_M, noise_rad=NOISE_RAD)
    held_out = dataset(truth, 100, seed=200 + seed, noise_m=NOISE_M, noise_rad=NOISE_RAD)
    result = identify(
        Problem(
            model,
            calibration,
            error_layout(model, offsets=offsets),
            known_base=True,
            known_marker=True,
        ),
        IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD),
    )
    floor = evaluate(truth, held_out).rms_position_m
    before = evaluate(model, held_out).rms_position_m
    after = evaluate(result.fit.calibrated, held_out).rms_position_m
    assert result.convergence.converged
    assert before > 20 * floor
    assert after <= 1.10 * floor, (after, floor)
    assert floor == pytest.approx(np.sqrt(3) * NOISE_M, rel=0.2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ur10_noise_twice_the_stated_sigma(seed):
    """The tracker is twice as noisy as the options say (0.1 mm / 0.2 mrad against 0.05 mm / 0.1 mrad).

    The fit itself does not suffer: with Gaussian noise the weights only scale the problem. The
    a-posteriori ``sigma_scale`` reports the factor. Measured for seeds 0, 1, 2:
    * held-out RMS / noise floor: 1.021, 1.025, 1.010 (floor 0.175, 0.172, 0.177 mm);
    * sigma_scale: 1.974, 2.116, 1.978;
    * nominal: 4.49, 3.35, 3.98 mm.
    """
    model = arm("ur10")
    truth, _ = perturbed(model, seed=seed)
    noise = dict(noise_m=2 * NOISE_M, noise_rad=2 * NOISE_RAD)
    calibration = dataset(truth, 100, seed=100 + seed, **noise)
    held_out = dataset(truth, 100, seed=200 + seed, **noise)
    result = identify(
        Problem(model, calibration, error_layout(model), known_base=True, known_marker=True),
        IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD),
    )
    floor = evaluate(truth, held_out).rms_position_m
    after = evaluate(result.fit.calibrated, held_out).rms_position_m
    assert result.convergence.converged
    assert floor == pytest.approx(np.sqrt(3) * 2 * NOISE_M, rel=0.2)
    assert after <= 1.10 * floor, (after, floor)
    assert result.statistics.sigma_scale == pytest.approx(2.0, rel=0.15)


SAG = 2e-4  # rad per unit of the gravity-torque term below


def sag(values):
    """Joint deflection under gravity, which the kinematic model does not have.

    The UR10 is stretched out horizontally at q = 0. So the gravity torque on the shoulder-lift joint
    (joint 2) goes as cos(q2) (upper arm) + cos(q2 + q3) (forearm), and on the elbow (joint 3) as
    cos(q2 + q3). A stiffness turns the torque into a deflection of the actual joint angle away from
    the encoder reading: up to 0.4 mrad at joint 2 and 0.2 mrad at joint 3."""
    q = np.array(values, dtype=float)
    q2, q23 = q[:, 1], q[:, 1] + q[:, 2]
    q[:, 1] += SAG * (np.cos(q2) + np.cos(q23))
    q[:, 2] += SAG * np.cos(q23)
    return q


def compliant_dataset(truth, n, seed):
    """Measurements of ``truth`` with the joints deflected by :func:`sag`, recorded at the encoder
    readings. The configurations and noise are drawn as by ``conftest.dataset`` with the same seed,
    so ``dataset(truth, n, seed, ...)`` is the same experiment without the sag."""
    rng = np.random.default_rng(seed)
    readings = random_configurations(truth, n, rng)
    seen = simulate_measurements(truth, sag(readings), rng, "pose", NOISE_M, NOISE_RAD)
    return MeasurementSet(truth.joints, readings, seen.positions, seen.rotations)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ur10_unmodelled_joint_compliance(seed):
    """Gravity sag of joints 2 and 3 is in the data; no error block can hold it.

    A sag that depends on the configuration is not a constant offset. The calibration absorbs what
    it can (the held-out error is below that of the true geometry, which ignores the sag), and the
    rest stays. Measured for seeds 0, 1, 2:
    * held-out RMS: 0.219, 0.235, 0.203 mm, i.e. 2.51, 2.74, 2.30 times the noise floor
      (0.087, 0.086, 0.088 mm);
    * true geometry without the sag: 0.281, 0.292, 0.248 mm;
    * nominal: 4.51, 3.39, 4.05 mm, i.e. 21, 14, 20 times the calibrated error;
    * sigma_scale: 2.24, 2.11, 2.18. The fit reports that the residuals exceed the stated noise.
    """
    model = arm("ur10")
    truth, _ = perturbed(model, seed=seed)
    calibration = compliant_dataset(truth, 100, seed=100 + seed)
    held_out = compliant_dataset(truth, 100, seed=200 + seed)
    result = identify(
        Problem(model, calibration, error_layout(model), known_base=True, known_marker=True),
        IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD),
    )
    floor = evaluate(
        truth, dataset(truth, 100, seed=200 + seed, noise_m=NOISE_M, noise_rad=NOISE_RAD)
    ).rms_position_m
    rigid_truth = evaluate(truth, held_out).rms_position_m
    before = evaluate(model, held_out).rms_position_m
    after = evaluate(result.fit.calibrated, held_out).rms_position_m
    assert result.convergence.converged
    assert 1.8 * floor < after < 3.5 * floor, (after, floor)
    assert after < rigid_truth
    assert before > 10 * after
    assert 1.6 < result.statistics.sigma_scale < 3.0
