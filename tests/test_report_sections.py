"""The report's per-marker and per-frame figures, origin changes against tolerances, noise and
prior."""

import json

import numpy as np
import pytest
from conftest import arm, perturbed

from modcal_pin import IdentifyOptions, Problem, identify
from modcal_pin.cli import main
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.priors import Tolerances
from modcal_pin.measurements.measurement_files import write_csv
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.output.origin_changes import implausible_warning, origin_changes
from modcal_pin.robot.spatial import rotation_angle


def markers(truth, q, rng, noise=(1e-4, 4e-4)):
    """Two markers on the UR10 tool, each with its own noise, in a device frame 1 m away."""
    offsets = [np.array([0.04, 0.0, 0.03]), np.array([-0.02, 0.05, 0.0])]
    poses = truth.frame_placements(q)
    points = [
        T[:3, :3] @ m + T[:3, 3] + [1.0, 0.3, -0.2] + rng.normal(0, s, 3)
        for T in poses
        for m, s in zip(offsets, noise)
    ]
    return MeasurementSet(
        truth.joints,
        np.repeat(q, 2, axis=0),
        np.array(points),
        None,
        (),
        tuple(str(k + 1) for _ in q for k in range(2)),
    )


def test_per_marker_figures_for_calibration_and_held_out_data(tmp_path, capsys):
    model = arm("ur10")
    truth, _ = perturbed(model, seed=6)
    rng = np.random.default_rng(2)
    write_csv(tmp_path / "fit.csv", markers(truth, random_configurations(model, 40, rng), rng))
    write_csv(tmp_path / "held.csv", markers(truth, random_configurations(model, 30, rng), rng))
    code = main(
        [
            "calibrate",
            "ur10",
            str(tmp_path / "fit.csv"),
            "--tool",
            "tool0",
            "--validate",
            str(tmp_path / "held.csv"),
            "--report",
            str(tmp_path / "r.json"),
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads((tmp_path / "r.json").read_text())
    for section, n in (("calibration", 40), ("validation", 30)):
        per_marker = report[section]["per_marker"]
        assert set(per_marker) == {"tool0:1", "tool0:2"}
        assert all(v["after"]["n"] == n for v in per_marker.values())
        # the markers' mean squares add up to the whole set's
        whole = report[section]["after"]["rms_position_m"] ** 2
        parts = np.mean([v["after"]["rms_position_m"] ** 2 for v in per_marker.values()])
        assert parts == pytest.approx(whole, rel=1e-9)
        rms = per_marker["tool0:2"]["after"]["rms_position_m"]
        assert (
            f"{section} marker tool0:2: RMS position error" in out and f"{rms * 1e3:.4f} mm" in out
        )
        assert (
            per_marker["tool0:2"]["after"]["rms_position_m"]
            > 2 * per_marker["tool0:1"]["after"]["rms_position_m"]
        )
    assert report["calibration"]["per_frame"]["tool0"]["after"]["n"] == 80
    assert set(report["noise"]["estimated"]) == {"position:tool0:1", "position:tool0:2"}


def test_origin_changes_are_the_urdf_change_with_an_honest_std():
    model = arm("ur10")
    truth, layout = perturbed(
        model, seed=9, error_m=2e-3, error_rad=2e-3, offset_rad=0.0, tool=False
    )
    rng = np.random.default_rng(4)
    data = markers(truth, random_configurations(model, 60, rng), rng, noise=(1e-4, 1e-4))
    result = identify(
        Problem(model, data, error_layout(model, tool=False)), IdentifyOptions(noise_m=1e-4)
    )
    changes = {c.joint: c for c in origin_changes(result)}
    assert list(changes) == sorted(changes, key=lambda j: -changes[j].translation_m)
    from modcal_pin.output.export import calibrated_origins

    old, new = (
        calibrated_origins(model, model, result.fit.layout),
        calibrated_origins(model, result.fit.calibrated, result.fit.layout),
    )
    for joint, c in changes.items():
        assert c.translation_m == pytest.approx(
            np.linalg.norm(new[joint][:3, 3] - old[joint][:3, 3]), abs=1e-15
        )
        assert c.rotation_rad == pytest.approx(
            float(rotation_angle(old[joint][:3, :3].T @ new[joint][:3, :3])), abs=1e-12
        )
        assert c.tolerance_m == 5e-3 and not c.implausible
    assert implausible_warning(origin_changes(result)) is None


def test_a_change_beyond_its_tolerance_is_named():
    model = arm("ur10")
    truth, _ = perturbed(model, seed=9, error_m=2e-3, error_rad=2e-3, offset_rad=0.0)
    rng = np.random.default_rng(4)
    data = markers(truth, random_configurations(model, 60, rng), rng, noise=(1e-5, 1e-5))
    tight = Tolerances(
        1e-5, 1e-5
    )  # 10 um / 10 urad: the data say clearly that the robot is farther off
    result = identify(
        Problem(model, data, error_layout(model, tool=False)),
        IdentifyOptions(tolerances=tight, prior=False),
    )
    warning = implausible_warning(origin_changes(result))
    assert warning is not None and "beyond their tolerance by more than 3 std" in warning
    named = [c.joint for c in origin_changes(result) if c.implausible]
    assert named and named[0] in warning


def test_origin_changes_carry_the_written_rpy_and_flag_gimbal_lock():
    """UR10 wrist_1_joint sits at pitch pi/2: a small turn about x has no rpy triple near the
    nominal's."""
    model = arm("ur10")
    layout = error_layout(model, tool=False)
    from modcal_pin.engine.error_geometry import ErrorParameters, apply_errors

    values = np.zeros(layout.size)
    values[layout.index("wrist_1_joint.rx")] = 2e-3
    values[layout.index("elbow_joint.dx")] = 1e-3
    calibrated = apply_errors(model, ErrorParameters(layout, values))
    truth_data = markers(
        calibrated,
        random_configurations(model, 30, np.random.default_rng(1)),
        np.random.default_rng(2),
        noise=(1e-5, 1e-5),
    )
    result = identify(
        Problem(model, truth_data, layout), IdentifyOptions(noise_m=1e-5, prior=False)
    )
    changes = {c.joint: c.as_dict() for c in origin_changes(result)}
    assert (
        changes["wrist_1_joint"]["rpy_far"] is True and changes["elbow_joint"]["rpy_far"] is False
    )
    q = changes["wrist_1_joint"]["quaternion"]
    assert len(q) == 4 and abs(np.linalg.norm(q) - 1) < 1e-12
