"""Calibrate a UR10 (example-robot-data) from simulated laser-tracker poses, with the Python API.

Run: python examples/calibrate_ur10.py [OUTPUT_FOLDER]
Writes truth.urdf and calibrated.urdf to OUTPUT_FOLDER (default: the current folder) and prints
the held-out errors of the nominal, calibrated and true models.
"""

import sys
from pathlib import Path

import numpy as np

from modcal_pin import (
    IdentifyOptions,
    Problem,
    apply_errors,
    error_layout,
    evaluate,
    export_urdf,
    identify,
    load_model,
)
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import random_errors, simulate_measurements

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
rng = np.random.default_rng(0)
model = load_model("ur10", ["tool0"])

# A "real" robot: 1 mm / 1 mrad placement errors, 1 mrad joint zero offsets, a perturbed tool mount.
truth_layout = error_layout(model, offsets=True)
truth = apply_errors(
    model, random_errors(truth_layout, rng, error_m=1e-3, error_rad=1e-3, offset_rad=1e-3)
)

# What a tracker records: 100 poses to calibrate on, 100 held out; 0.05 mm / 0.1 mrad noise per axis.
noise = dict(noise_m=0.05e-3, noise_rad=0.1e-3)
calibration = simulate_measurements(truth, random_configurations(model, 100, rng), rng, **noise)
held_out = simulate_measurements(truth, random_configurations(model, 100, rng), rng, **noise)

layout = error_layout(model)  # 6-parameter dyads + the tool block
# Simulated data are in the robot's root frame and measure tool0's origin: nothing to register.
# (Real tracker data: leave both False, and the device frame and marker are estimated beside the robot.)
result = identify(
    Problem(model, calibration, layout, known_base=True, known_marker=True),
    IdentifyOptions(**noise),
)
print(
    f"{result.statistics.n_identifiable} of {result.fit.n_parameters} parameters identifiable, "
    f"{result.convergence.iterations} iterations in {result.convergence.time_s:.3f} s"
)
for label, m in (
    ("nominal", model),
    ("calibrated", result.fit.calibrated),
    ("true (noise floor)", truth),
):
    print(
        f"held-out RMS position error, {label}: {evaluate(m, held_out).rms_position_m * 1e3:.4f} mm"
    )
print(
    "not identifiable from these data:",
    *(c.text for c in result.fit.unidentifiable[:3]),
    "...",
    sep="\n  ",
)

(out / "truth.urdf").write_text(export_urdf(model, truth, truth_layout))
(out / "calibrated.urdf").write_text(export_urdf(model, result.fit.calibrated, layout))
