"""A misfit is an error, not a calibration: gross cases exit 1 and write nothing, naming the
cause."""

import json
import os

import numpy as np
import pytest
from conftest import arm, perturbed

from modcal_pin.cli import main
from modcal_pin.measurements.measurement_files import write_csv
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import simulate_measurements
from modcal_pin.robot.spatial import matrix_to_quaternion, quaternion_to_matrix, rpy_to_matrix


@pytest.fixture(scope="module")
def device_data():
    """60 UR10 tool poses seen from a tracker 2 m away (0.05 mm / 0.1 mrad noise), and the truth."""
    model = arm("ur10")
    truth, _ = perturbed(model, seed=7)
    rng = np.random.default_rng(0)
    q = random_configurations(model, 60, rng)
    G = np.eye(4)
    G[:3, :3] = rpy_to_matrix(np.array([0.1, -0.2, 1.0]))
    G[:3, 3] = [2.0, 1.0, 0.5]
    return truth, q, G, simulate_measurements(truth, q, rng, "pose", 5e-5, 1e-4).transformed(G)


def calibrate(tmp_path, capsys, data, robot="ur10", *flags):
    write_csv(tmp_path / "data.csv", data)
    code = main(
        [
            "calibrate",
            robot,
            str(tmp_path / "data.csv"),
            "--tool",
            "tool0",
            "-o",
            str(tmp_path / "c.urdf"),
            "--report",
            str(tmp_path / "r.json"),
            *flags,
        ]
    )
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(tmp_path, code, err, *words):
    assert (
        code == 1
        and err.count("\n") == 1
        and err.startswith("modcal: error: the fit is no calibration")
    )
    for word in words:
        assert word in err, err
    assert sorted(os.listdir(tmp_path)) == ["data.csv"]  # nothing written


def test_good_data_calibrate(tmp_path, capsys, device_data):
    code, out, err = calibrate(tmp_path, capsys, device_data[3])
    assert code == 0, err
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["misfit"]["gross"] is False and "noise estimated" in out


def test_another_robot_is_refused(tmp_path, capsys, device_data):
    code, _, err = calibrate(tmp_path, capsys, device_data[3], "ur5")
    assert_refused(tmp_path, code, err, "its tolerance of 5 mm", "check the robot")


def test_swapped_position_columns_are_refused_and_named(tmp_path, capsys, device_data):
    data = device_data[3]
    P = data.positions[:, [1, 0, 2]]
    swapped = MeasurementSet(data.joint_names, data.joint_values, P)
    code, _, err = calibrate(tmp_path, capsys, swapped)
    assert_refused(tmp_path, code, err, "mirrored", "beyond any measuring device")


def test_scalar_first_quaternions_are_refused_and_named(tmp_path, capsys, device_data):
    data = device_data[3]
    q = matrix_to_quaternion(data.rotations)
    wrong = quaternion_to_matrix(np.column_stack([q[:, 3], q[:, 0], q[:, 1], q[:, 2]]))
    code, _, err = calibrate(
        tmp_path, capsys, MeasurementSet(data.joint_names, data.joint_values, data.positions, wrong)
    )
    assert_refused(tmp_path, code, err, "scalar-first")


def test_known_base_on_device_frame_data_is_refused_and_named(tmp_path, capsys, device_data):
    code, _, err = calibrate(tmp_path, capsys, device_data[3], "ur10", "--known-base")
    assert_refused(tmp_path, code, err, "drop --known-base")


def test_understated_noise_is_refused_in_numbers_and_accept_misfit_writes(
    tmp_path, capsys, device_data
):
    truth, q, G, _ = device_data
    noisy = simulate_measurements(
        truth, q, np.random.default_rng(1), "pose", 5e-3, 1e-4
    ).transformed(G)
    code, _, err = calibrate(
        tmp_path, capsys, noisy, "ur10", "--noise-mm", "0.05", "--noise-mrad", "0.1"
    )
    assert_refused(tmp_path, code, err, "x the stated noise (0.05 mm per axis)")
    code, _, err = calibrate(
        tmp_path,
        capsys,
        noisy,
        "ur10",
        "--noise-mm",
        "0.05",
        "--noise-mrad",
        "0.1",
        "--accept-misfit",
    )
    assert (
        code == 0 and "written because of --accept-misfit" in err and (tmp_path / "c.urdf").exists()
    )
    assert json.loads((tmp_path / "r.json").read_text())["misfit"]["gross"] is True


def test_a_milder_mismatch_is_a_warning_in_numbers(tmp_path, capsys, device_data):
    truth, q, G, _ = device_data
    noisy = simulate_measurements(
        truth, q, np.random.default_rng(2), "pose", 3e-4, 1e-4
    ).transformed(G)
    code, _, err = calibrate(
        tmp_path, capsys, noisy, "ur10", "--noise-mm", "0.05", "--noise-mrad", "0.1"
    )
    assert code == 0 and "modcal: warning: the position residuals are" in err
    ratio = json.loads((tmp_path / "r.json").read_text())["misfit"]["noise_ratios"]["position"]
    assert 4 < ratio < 8  # 0.3 mm against 0.05 mm stated
    assert f"{ratio:.3g}x the stated noise" in err
