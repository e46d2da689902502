"""Figures of the registration on simulated data: device-frame invariance, idempotence, bad rows,
honest sigmas. The tests assert them; this prints them (about 20 s).

    python examples/registration_figures.py
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from modcal_pin import (
    IdentifyOptions,
    MeasurementSet,
    Problem,
    error_layout,
    evaluate,
    export_urdf,
    identify,
    load_model,
)
from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.exceptions import ModcalError
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.output.export import calibrated_origins
from modcal_pin.planning.prediction import predicted_position_std
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import rotation_angle

NOISE_M = 0.05e-3
TOOLS = {"ur10": "tool0", "panda": "panda_hand_tcp"}


def far_frame() -> np.ndarray:
    """A device 0.5 m and 170 degrees away from the robot's root."""
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    T = np.eye(4)
    T[:3, :3] = pin.exp3(np.radians(170.0) * axis)
    T[:3, 3] = [0.3, 0.0, -0.4]
    return T


def setup(name: str, seed: int = 0, poses: int = 60):
    """A robot, its perturbed truth (1 mm / 1 mrad placements, 1 mrad offsets), position data."""
    model = load_model(name, [TOOLS[name]])
    rng = np.random.default_rng(seed)
    truth = apply_errors(
        model, random_errors(error_layout(model, offsets=True), rng, 1e-3, 1e-3, 1e-3)
    )
    data = simulate_measurements(
        truth, random_configurations(model, poses, rng), rng, "position", NOISE_M
    )
    held_out = simulate_measurements(
        truth, random_configurations(model, 100, rng), rng, "position", NOISE_M
    )
    return model, truth, data, held_out


def largest_move(model, result) -> tuple[float, float]:
    new = calibrated_origins(model, result.fit.calibrated, result.fit.layout)
    old = calibrated_origins(model, model, result.fit.layout)
    return (
        max(np.linalg.norm(new[j][:3, 3] - old[j][:3, 3]) for j in new),
        max(float(rotation_angle(old[j][:3, :3].T @ new[j][:3, :3])) for j in new),
    )


def held_out_rms(result, held_out) -> float:
    return evaluate(
        result.fit.calibrated, held_out, registration=result.registration.fitted
    ).rms_position_m


def invariance(name: str) -> None:
    model, _, data, _ = setup(name)
    layout, options = error_layout(model, tool=False), IdentifyOptions(noise_m=NOISE_M)
    G = far_frame()
    near, far = (
        identify(Problem(model, data, layout), options),
        identify(Problem(model, data.transformed(G), layout), options),
    )
    q = random_configurations(model, 1000, np.random.default_rng(1))
    gap = np.linalg.norm(
        near.fit.calibrated.frame_placements(q)[:, :3, 3]
        - far.fit.calibrated.frame_placements(q)[:, :3, 3],
        axis=1,
    ).max()
    registration_gap = np.abs(
        far.registration.fitted.base - G @ near.registration.fitted.base
    ).max()
    moves = [largest_move(model, r) for r in (near, far)]
    print(
        f"{name}: device frame 0.5 m / 170 deg away: calibrated FK differs by {gap * 1e6:.2e} um "
        f"(max over 1000 configurations), registrations by {registration_gap:.1e} beyond the "
        f"applied frame; RMS {near.statistics.after.rms_position_m * 1e3:.4f} / "
        f"{far.statistics.after.rms_position_m * 1e3:.4f} mm; largest origin change "
        f"{max(m for m, _ in moves) * 1e3:.2f} mm / {max(a for _, a in moves) * 1e3:.2f} mrad"
    )


def idempotence() -> None:
    model, _, data, held_out = setup("ur10")
    options = IdentifyOptions(noise_m=NOISE_M)
    first = identify(Problem(model, data, error_layout(model, tool=False)), options)
    again_model = from_urdf_text(
        export_urdf(model, first.fit.calibrated, first.fit.layout), model.frames
    )
    again = identify(Problem(again_model, data, error_layout(again_model, tool=False)), options)
    q = random_configurations(model, 1000, np.random.default_rng(2))
    gap = np.linalg.norm(
        first.fit.calibrated.frame_placements(q)[:, :3, 3]
        - again.fit.calibrated.frame_placements(q)[:, :3, 3],
        axis=1,
    ).max()
    one, two = held_out_rms(first, held_out), held_out_rms(again, held_out)
    print(
        f"ur10: calibrating the calibrated URDF again: FK changes by {gap * 1e6:.2e} um, held-out "
        f"{one * 1e3:.5f} -> {two * 1e3:.5f} mm ({(two - one) / one:+.2e}), identifiable "
        f"{first.statistics.n_identifiable} -> {again.statistics.n_identifiable}"
    )


def bad_rows() -> None:
    model, _, data, held_out = setup("ur10", seed=3, poses=100)
    bad = np.random.default_rng(4).choice(len(data), 5, replace=False)
    positions = np.array(data.positions)
    directions = np.random.default_rng(5).normal(size=(5, 3))
    positions[bad] += 0.01 * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    dirty = MeasurementSet(data.joint_names, data.joint_values, positions)
    layout = error_layout(model, tool=False)
    clean = held_out_rms(
        identify(Problem(model, data, layout), IdentifyOptions(noise_m=NOISE_M)), held_out
    )
    print(
        f"ur10, 5 of 100 rows moved by 10 mm (rows {sorted(bad.tolist())}); clean "
        f"fit held-out {clean * 1e3:.4f} mm"
    )
    for loss in ("linear", "huber", "soft_l1", "cauchy"):
        result = identify(
            Problem(model, dirty, layout), IdentifyOptions(noise_m=NOISE_M, loss=loss)
        )
        found = sorted(o.row for o in result.statistics.outliers)
        print(
            f"  {loss:8s} held-out {held_out_rms(result, held_out) * 1e3:.4f} mm "
            f"({held_out_rms(result, held_out) / clean:.2f} x clean); outliers {found}"
        )
    try:
        identify(
            Problem(model, data.subset(np.arange(5)), layout), IdentifyOptions(noise_m=NOISE_M)
        )
    except ModcalError as err:
        print(f"  5 poses: {err}")


def honest_sigmas(repetitions: int = 200) -> None:
    model, truth, data, _ = setup("ur10", seed=9, poses=40)
    rng = np.random.default_rng(10)
    exact = truth.frame_placements(data.joint_values)[:, :3, 3]
    probe = random_configurations(model, 8, rng)
    expected = truth.frame_placements(probe)[:, :3, 3]
    layout, ratios = error_layout(model, tool=False), []
    for _ in range(repetitions):
        noisy = MeasurementSet(
            data.joint_names, data.joint_values, exact + rng.normal(0, NOISE_M, exact.shape)
        )
        result = identify(Problem(model, noisy, layout), IdentifyOptions(noise_m=NOISE_M))
        predicted = result.registration.fitted.predict(
            result.fit.calibrated.frame_placements(probe), np.zeros(len(probe), int)
        )
        ratios.append((predicted[:, :3, 3] - expected) / predicted_position_std(result, probe))
    print(
        f"ur10, {repetitions} repetitions: prediction error / predicted sigma has variance "
        f"{np.var(np.array(ratios)):.3f} (1 is honest)"
    )


if __name__ == "__main__":
    invariance("ur10")
    invariance("panda")
    idempotence()
    bad_rows()
    honest_sigmas()
