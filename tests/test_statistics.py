"""Held-out accuracy against the noise floor (FIGAROH's UR10 setup, DESIGN section 8)."""

import numpy as np
import pytest

from modcal_pin.error_model import error_layout
from modcal_pin.identify import IdentifyOptions, evaluate, identify

from conftest import arm, dataset, perturbed

NOISE_M, NOISE_RAD = 0.05e-3, 0.1e-3


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("offsets", [False, True])
def test_ur10_held_out_error_reaches_the_noise_floor(seed, offsets):
    model = arm("ur10")
    truth, _ = perturbed(model, seed=seed, error_m=1e-3, error_rad=1e-3, offset_rad=1e-3)
    calibration = dataset(truth, 100, seed=100 + seed, noise_m=NOISE_M, noise_rad=NOISE_RAD)
    held_out = dataset(truth, 100, seed=200 + seed, noise_m=NOISE_M, noise_rad=NOISE_RAD)
    result = identify(model, calibration, error_layout(model, offsets=offsets),
                      IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD), known_base=True, known_marker=True)
    floor = evaluate(truth, held_out).rms_position_m
    before = evaluate(model, held_out).rms_position_m
    after = evaluate(result.calibrated, held_out).rms_position_m
    assert result.converged
    assert before > 20 * floor
    assert after <= 1.10 * floor, (after, floor)
    assert floor == pytest.approx(np.sqrt(3) * NOISE_M, rel=0.2)
