"""Hard problems fail loudly: rank-deficient data, huge initial errors, near-singular poses, an
iteration cut short. Each converges to the truth where the data determine it, or ends with
``converged: false``, a reason and a warning on stderr; the report names the unidentifiable
directions; a written URDF never holds NaN."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import perturbed

from modcal_pin.cli import main
from modcal_pin.measurements.measurement_files import write_csv
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import simulate_measurements
from modcal_pin.robot.loading import from_urdf_file, load_model

NOISE_M, NOISE_RAD = 5e-5, 1e-4


@pytest.fixture(scope="module")
def ur10():
    model = load_model("ur10", ["tool0"])
    truth, _ = perturbed(model, seed=11)
    return model, truth


def measured(truth, values, seed=0):
    rng = np.random.default_rng(seed)
    return simulate_measurements(truth, values, rng, "pose", NOISE_M, NOISE_RAD)


def calibrate(capsys, tmp_path, data, *flags):
    """Calibrate the UR10 on ``data`` (root frame, known marker); the report, stderr and the URDF
    text."""
    write_csv(tmp_path / "data.csv", data)
    code = main(
        [
            "calibrate",
            "ur10",
            str(tmp_path / "data.csv"),
            "--tool",
            "tool0",
            "--known-base",
            "--known-marker",
            "-o",
            str(tmp_path / "cal.urdf"),
            "--report",
            str(tmp_path / "r.json"),
            *map(str, flags),
        ]
    )
    _, err = capsys.readouterr()
    assert code == 0, err
    text = (tmp_path / "cal.urdf").read_text()
    assert "nan" not in text.lower() and "inf" not in text.replace("info", "").lower()
    return json.loads((tmp_path / "r.json").read_text()), err, text


def held_out_error(tmp_path, truth, values) -> float:
    """Max position error [m] of the written calibrated URDF against the truth at ``values``."""
    calibrated = from_urdf_file(tmp_path / "cal.urdf", ["tool0"])
    return float(
        np.max(
            np.linalg.norm(
                calibrated.frame_placements(values)[:, :3, 3]
                - truth.frame_placements(values)[:, :3, 3],
                axis=1,
            )
        )
    )


def test_rank_deficient_data_name_what_they_cannot_see(ur10, tmp_path, capsys):
    """Only the first three joints move: the wrist's placements cannot be told apart. The fit
    explains the data, says so on stderr and lists the unidentifiable directions; the model holds
    where measured."""
    model, truth = ur10
    rng = np.random.default_rng(1)
    values = random_configurations(model, 60, rng)
    values[:, 3:] = [0.3, -1.1, 0.7]
    report, err, _ = calibrate(capsys, tmp_path, measured(truth, values))
    assert report["converged"] and report["stop_reason"]
    assert report["n_identifiable"] < 30 and report["unidentifiable"]
    assert any("wrist" in combination for combination in report["unidentifiable"])
    assert "modcal: warning: the data identify" in err and "well-spread poses identify 30" in err
    assert report["calibration"]["after"]["rms_position_m"] < 2 * math.sqrt(3) * NOISE_M
    near = values[:10].copy()
    near[:, :3] += rng.normal(0, 0.05, (10, 3))  # close to the measured set: still right
    assert held_out_error(tmp_path, truth, near) < 3e-4


def test_huge_initial_errors_converge_to_the_truth(tmp_path, capsys):
    """5 cm and 0.1 rad errors on every placement (the nominal robot is off by decimetres)."""
    model = load_model("ur10", ["tool0"])
    truth, _ = perturbed(model, seed=12, error_m=0.05, error_rad=0.1, offset_rad=0.1)
    rng = np.random.default_rng(2)
    values = random_configurations(model, 80, rng)
    report, err, _ = calibrate(
        capsys,
        tmp_path,
        measured(truth, values),
        "--model",
        "7",
        "--tolerance-mm",
        "50",
        "--tolerance-mrad",
        "100",
    )  # tolerances that allow them
    assert report["calibration"]["before"]["rms_position_m"] > 0.05
    assert report["converged"] and report["n_identifiable"] == 30
    assert "did not converge" not in err and "the data identify" not in err
    assert held_out_error(tmp_path, truth, random_configurations(model, 50, rng)) < 5e-4


def test_near_singular_poses_leave_their_directions_unidentified(ur10, tmp_path, capsys):
    """The wrist at its singularity (wrist_2 = 0: wrist_1 and wrist_3 axes aligned) in every pose,
    up to a microradian: their combination is not determined, and the report says which it is."""
    model, truth = ur10
    rng = np.random.default_rng(3)
    values = random_configurations(model, 60, rng)
    values[:, 4] = rng.normal(0, 1e-6, 60)
    report, err, _ = calibrate(capsys, tmp_path, measured(truth, values))
    assert report["converged"] and report["n_identifiable"] < 30
    assert report["unidentifiable"] and "the data identify" in err
    assert report["calibration"]["after"]["rms_position_m"] < 2 * math.sqrt(3) * NOISE_M
    singular = random_configurations(model, 20, rng)
    singular[:, 4] = 0.0
    assert held_out_error(tmp_path, truth, singular) < 3e-4


def test_an_iteration_cut_short_says_so(tmp_path, capsys):
    """One iteration from a start decimetres off: not converged, with the reason, in the report and
    on stderr."""
    model = load_model("ur10", ["tool0"])
    truth, _ = perturbed(model, seed=13, error_m=0.05, error_rad=0.1)
    values = random_configurations(model, 60, np.random.default_rng(4))
    write_csv(tmp_path / "data.csv", measured(truth, values))
    code = main(
        [
            "calibrate",
            "ur10",
            str(tmp_path / "data.csv"),
            "--tool",
            "tool0",
            "--known-base",
            "--known-marker",
            "-o",
            str(tmp_path / "cal.urdf"),
            "--max-iterations",
            "1",
        ]
    )
    _, err = capsys.readouterr()
    assert (
        code == 1 and "the fit stopped before converging (reached the iteration limit)" in err
    )  # no calibration
    assert not (tmp_path / "cal.urdf").exists()
    report, err, _ = calibrate(
        capsys, tmp_path, measured(truth, values), "--max-iterations", "1", "--accept-misfit"
    )
    assert report["converged"] is False and report["stop_reason"] == "reached the iteration limit"
    assert report["iterations"] == 1 and report["unidentifiable"]
    assert any("did not converge" in w for w in report["warnings"])
    assert (
        "modcal: warning: the identification did not converge (reached "
        "the iteration limit, 1 iteration)" in err
    )
    assert "--damping lm" in err  # the library's damping="lm" in the flag's words
    assert (
        report["calibration"]["after"]["rms_position_m"] > 10 * NOISE_M
    )  # and indeed not at the noise floor


def test_an_absurd_start_does_not_pass_for_a_result(tmp_path, capsys):
    """Errors of 0.5 m and 1 rad: the linearisation does not reach the truth from the nominal robot.
    The run is refused as no calibration, saying why; with --accept-misfit it writes finite values,
    not NaN, and says it did not converge."""
    model = load_model("ur10", ["tool0"])
    truth, _ = perturbed(model, seed=14, error_m=0.5, error_rad=1.0, offset_rad=1.0)
    values = random_configurations(model, 60, np.random.default_rng(5))
    write_csv(tmp_path / "data.csv", measured(truth, values))
    code = main(
        [
            "calibrate",
            "ur10",
            str(tmp_path / "data.csv"),
            "--tool",
            "tool0",
            "--known-base",
            "--known-marker",
            "-o",
            str(tmp_path / "cal.urdf"),
        ]
    )
    _, err = capsys.readouterr()
    assert (
        code == 1 and "beyond any measuring device" in err and not (tmp_path / "cal.urdf").exists()
    )
    report, err, _ = calibrate(capsys, tmp_path, measured(truth, values), "--accept-misfit")
    after = report["calibration"]["after"]["rms_position_m"]
    assert math.isfinite(after) and all(math.isfinite(p["value"]) for p in report["parameters"])
    assert after > 0.1  # decimetres off: it would be a wrong answer, were it not said
    assert report["misfit"]["gross"] is True and "written because of --accept-misfit" in err
