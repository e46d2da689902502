"""The planning commands: select-poses, score-poses and simulate --configurations, end to end."""

import json

import numpy as np
import pytest

from modcal_pin.cli import main
from modcal_pin.measurements.configuration_files import read_configurations
from modcal_pin.measurements.measurement_files import read_csv
from modcal_pin.robot.loading import from_urdf_file, load_model

PLAN_KEYS = {
    "observability",
    "predicted",
    "random_best",
    "table",
    "criterion",
    "choose",
    "candidates",
    "noise",
}


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plan")
    code = main(
        [
            "select-poses",
            "ur10",
            "--tool",
            "tool0",
            "--choose",
            "20",
            "--candidates",
            "500",
            "--measure",
            "position",
            "--known-base",
            "--known-marker",
            "--table",
            "10,30",
            "-o",
            str(folder / "poses.csv"),
            "--report",
            str(folder / "plan.json"),
        ]
    )
    assert code == 0
    return folder


def test_select_poses_writes_replayable_configurations_and_a_report(plan):
    model = load_model("ur10", ["tool0"])
    values = read_configurations(plan / "poses.csv", model)
    assert values.shape == (20, 6) and len(np.unique(values, axis=0)) == 20
    assert (plan / "poses.csv").read_text().splitlines()[0] == ",".join(model.joints)
    report = json.loads((plan / "plan.json").read_text())
    assert PLAN_KEYS <= set(report)
    assert set(report["observability"]) >= {"O1", "O2", "O3", "O4", "O5", "D"}
    assert set(report["predicted"]) == {
        "model_rms_position_m",
        "heldout_rms_position_m",
    }  # position data
    assert [row["k"] for row in report["table"]] == [10, 30]
    # more poses predict less error, and the chosen set beats the best random one on the
    # criterion (I)
    ten, thirty = (row["predicted"]["model_rms_position_m"] for row in report["table"])
    assert ten > report["predicted"]["model_rms_position_m"] > thirty
    assert (
        report["predicted"]["model_rms_position_m"]
        < report["random_best"]["predicted"]["model_rms_position_m"]
    )


def test_simulate_measures_exactly_the_configurations_given(plan, tmp_path, capsys):
    code, out, err = run(
        capsys,
        "simulate",
        "ur10",
        "--tool",
        "tool0",
        "--configurations",
        plan / "poses.csv",
        "--measure",
        "position",
        "--truth-out",
        tmp_path / "truth.urdf",
        "-o",
        tmp_path / "d.csv",
    )
    assert code == 0, err
    data = read_csv(tmp_path / "d.csv")
    model = load_model("ur10", ["tool0"])
    assert np.array_equal(
        data.values_for(model.joints), read_configurations(plan / "poses.csv", model)
    )
    truth = from_urdf_file(tmp_path / "truth.urdf", ["tool0"])
    error = truth.frame_placements(data.values_for(truth.joints))[:, :3, 3] - data.positions
    assert np.sqrt(np.mean(error**2)) < 2e-4  # the truth measured with 0.05 mm noise


def test_score_poses_agrees_with_the_plan(plan, tmp_path, capsys):
    code, out, err = run(
        capsys,
        "score-poses",
        "ur10",
        plan / "poses.csv",
        "--tool",
        "tool0",
        "--measure",
        "position",
        "--known-base",
        "--known-marker",
        "--report",
        tmp_path / "score.json",
    )
    assert code == 0, err
    assert "observability: O1" in out and "predicted after calibration: model error" in out
    score = json.loads((tmp_path / "score.json").read_text())
    planned = json.loads((plan / "plan.json").read_text())
    assert score["observability"]["D"] == pytest.approx(planned["observability"]["D"], rel=1e-6)
    assert score["predicted"]["model_rms_position_m"] == pytest.approx(
        planned["predicted"]["model_rms_position_m"], rel=0.1
    )  # averaged over other random configurations


def test_calibrate_reports_observability(plan, tmp_path, capsys):
    assert (
        run(
            capsys,
            "simulate",
            "ur10",
            "--tool",
            "tool0",
            "--configurations",
            plan / "poses.csv",
            "--measure",
            "position",
            "-o",
            tmp_path / "d.csv",
        )[0]
        == 0
    )
    code, out, err = run(
        capsys,
        "calibrate",
        "ur10",
        tmp_path / "d.csv",
        "--tool",
        "tool0",
        "--known-base",
        "--known-marker",
        "--report",
        tmp_path / "r.json",
    )
    assert code == 0, err
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["observability"]["n_poses"] == 20 and report["observability"]["O3"] > 0


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--choose", "0"], "--choose 0"),
        (["--choose", "30", "--candidates", "20"], "--choose 30"),
        (["--choose", "5", "--joint-range", "elbow_joint"], "--joint-range 'elbow_joint'"),
        (["--choose", "5", "--joint-range", "elbow=0:1"], "--joint-range"),
        (["--choose", "5", "--workspace", "0,1,0,1"], "--workspace"),
        (["--choose", "5", "--noise-mm", "-1"], "--noise-mm"),
        (["--choose", "5", "--table", "10,x"], "--table"),
        (["--choose", "5", "--keep", "missing.csv"], "missing.csv"),
    ],
)
def test_select_poses_bad_flags_exit_1_with_one_line(tmp_path, capsys, argv, flag):
    code, out, err = run(
        capsys, "select-poses", "ur10", "--tool", "tool0", "-o", tmp_path / "p.csv", *argv
    )
    assert code == 1 and len(err.strip().splitlines()) == 1 and flag in err, err
    assert "Traceback" not in err and not (tmp_path / "p.csv").exists()
