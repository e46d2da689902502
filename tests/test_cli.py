"""The modcal command line: its contracts (files, report keys, exit codes)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import arm, ur10_with_marker

from modcal_pin.cli import main
from modcal_pin.measurements.measurement_files import read_csv
from modcal_pin.robot.loading import from_urdf_file

REPORT_KEYS = {
    "model",
    "measure",
    "n_parameters",
    "n_identifiable",
    "iterations",
    "converged",
    "time_s",
    "calibration",
    "parameters",
    "unidentifiable",
}


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sim")
    code = main(
        [
            "simulate",
            "ur10",
            "--tool",
            "tool0",
            "--poses",
            "80",
            "--seed",
            "3",
            "--truth-out",
            str(folder / "truth.urdf"),
            "-o",
            str(folder / "data.csv"),
            "--validation-poses",
            "60",
            "--validation-out",
            str(folder / "valid.csv"),
        ]
    )
    assert code == 0
    return folder


def test_simulate_writes_data_and_truth(simulated):
    data = read_csv(simulated / "data.csv")
    assert len(data) == 80 and data.measure == "pose"
    assert len(read_csv(simulated / "valid.csv")) == 60
    truth = from_urdf_file(simulated / "truth.urdf", ["tool0"])
    T = truth.frame_placements(data.values_for(truth.joints))
    assert (
        np.sqrt(np.mean(np.sum((T[:, :3, 3] - data.positions) ** 2, axis=1))) < 3e-4
    )  # noise only


@pytest.mark.parametrize("model_kind", ["6", "7"])
def test_calibrate_writes_urdf_and_report(simulated, tmp_path, capsys, model_kind):
    code, out, err = run(
        capsys,
        "calibrate",
        "ur10",
        simulated / "data.csv",
        "--tool",
        "tool0",
        "--model",
        model_kind,
        "--known-base",
        "--known-marker",
        "--validate",
        simulated / "valid.csv",
        "-o",
        tmp_path / "cal.urdf",
        "--report",
        tmp_path / "r.json",
    )
    assert code == 0 and err == ""
    assert "30 of" in out and "validation RMS" in out
    report = json.loads((tmp_path / "r.json").read_text())
    assert REPORT_KEYS <= set(report) and report["converged"] is True
    assert report["n_identifiable"] == 30 and report["n_parameters"] == (
        42 if model_kind == "6" else 48
    )
    for part in ("calibration", "validation"):
        for when in ("before", "after"):
            assert {"rms_position_m", "max_position_m", "rms_orientation_rad"} <= set(
                report[part][when]
            )
    assert (
        report["validation"]["after"]["rms_position_m"]
        < 1.2e-4
        < report["validation"]["before"]["rms_position_m"]
    )
    assert {"name", "value", "std"} <= set(report["parameters"][0])
    calibrated = from_urdf_file(tmp_path / "cal.urdf", ["tool0"])
    truth = from_urdf_file(simulated / "truth.urdf", ["tool0"])
    q = np.random.default_rng(0).uniform(-3, 3, (50, 6))
    err = np.linalg.norm(
        calibrated.frame_placements(q)[:, :3, 3] - truth.frame_placements(q)[:, :3, 3], axis=1
    )
    assert err.max() < 1e-4


def test_position_only_and_several_frames(tmp_path, capsys):
    urdf = tmp_path / "marker.urdf"
    urdf.write_text(ur10_with_marker())
    code, out, _ = run(
        capsys,
        "simulate",
        urdf,
        "--tool",
        "tool0,marker",
        "--poses",
        "40",
        "--measure",
        "position",
        "--noise-mm",
        "0",
        "-o",
        tmp_path / "d.csv",
    )
    assert code == 0
    assert read_csv(tmp_path / "d.csv").frames[:2] == ("tool0", "marker")
    code, out, _ = run(
        capsys,
        "calibrate",
        urdf,
        tmp_path / "d.csv",
        "--tool",
        "tool0",
        "--tool",
        "marker",
        "--known-base",
        "--known-marker",
        "--no-prior",
        "--report",
        tmp_path / "r.json",
    )
    report = json.loads((tmp_path / "r.json").read_text())
    assert (
        code == 0
        and report["measure"] == "position"
        and report["calibration"]["after"]["rms_position_m"] < 1e-9
    )


def test_bad_inputs_exit_1_with_one_line(simulated, tmp_path, capsys):
    cases = [
        ("calibrate", "ur10", tmp_path / "missing.csv", "--tool", "tool0"),
        ("calibrate", "ur10", simulated / "data.csv", "--tool", "tool7"),
        ("calibrate", "nonexistent.urdf", simulated / "data.csv", "--tool", "tool0"),
        ("calibrate", "panda", simulated / "data.csv", "--tool", "panda_hand_tcp"),
        ("simulate", "ur10", "--tool", "tool0", "--poses", "0", "-o", tmp_path / "x.csv"),
        (
            "simulate",
            "ur10",
            "--tool",
            "tool0",
            "--poses",
            "5",
            "--noise-mm",
            "-1",
            "-o",
            tmp_path / "x.csv",
        ),
        ("calibrate", "ur10", simulated / "data.csv", "--tool", "tool0", "--noise-mm", "0"),
    ]
    for argv in cases:
        code, out, err = run(capsys, *argv)
        assert code == 1, argv
        assert (
            err.count("\n") == 1 and err.startswith("modcal: error: ") and "Traceback" not in err
        ), err


def test_max_std_reaches_the_solver(simulated, tmp_path, capsys):
    code, _, _ = run(
        capsys,
        "calibrate",
        "ur10",
        simulated / "data.csv",
        "--tool",
        "tool0",
        "--known-base",
        "--known-marker",
        "--max-std",
        "0",
        "--report",
        tmp_path / "r.json",
    )
    assert code == 0 and json.loads((tmp_path / "r.json").read_text())["options"]["max_std"] == 0.0
    code, _, err = run(
        capsys, "calibrate", "ur10", simulated / "data.csv", "--tool", "tool0", "--max-std", "-1"
    )
    assert code == 1 and "--max-std -1" in err and "max_std" not in err and err.count("\n") == 1


def test_library_parameters_are_named_as_flags_on_the_command_line(simulated, tmp_path, capsys):
    data = read_csv(simulated / "data.csv")
    lines = ["x,y,z," + ",".join(data.joint_names)]
    lines += [
        ",".join(repr(float(v)) for v in list(p * 1e3) + list(q))
        for p, q in zip(data.positions, data.joint_values)
    ]
    (tmp_path / "mm.csv").write_text("\n".join(lines) + "\n")
    code, _, err = run(capsys, "calibrate", "ur10", tmp_path / "mm.csv", "--tool", "tool0")
    assert code == 1 and "--position-units mm" in err and "position_unit" not in err
    code, _, err = run(
        capsys,
        "calibrate",
        "ur10",
        tmp_path / "mm.csv",
        "--tool",
        "tool0",
        "--units",
        "mm",
        "--measure",
        "pose",
    )
    assert code == 1 and "--measure position" in err


def test_a_frame_without_a_mount_gets_no_tool_block_and_a_note(tmp_path, capsys):
    code, out, err = run(
        capsys, "simulate", "z1", "--tool", "link06", "--poses", "30", "-o", tmp_path / "z1.csv"
    )
    assert (
        code == 0 and "no tool block" in err and "(42 error parameters)" in out
    )  # 6 x 7, no tool block
    code, out, err = run(
        capsys,
        "calibrate",
        "z1",
        tmp_path / "z1.csv",
        "--tool",
        "link06",
        "--known-base",
        "--known-marker",
    )
    assert code == 0 and "no tool block" in err and "of 36 parameters" in out


def test_inputs_are_never_overwritten(simulated, capsys):
    before = (simulated / "data.csv").read_bytes()
    code, _, err = run(
        capsys,
        "calibrate",
        "ur10",
        simulated / "data.csv",
        "--tool",
        "tool0",
        "-o",
        simulated / "data.csv",
    )
    assert code == 1 and "also an input" in err
    assert (simulated / "data.csv").read_bytes() == before


def test_failed_run_leaves_existing_outputs_alone(simulated, tmp_path, capsys):
    out = tmp_path / "cal.urdf"
    out.write_text("previous")
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z\n1,2\n")
    code, _, _ = run(
        capsys,
        "calibrate",
        "ur10",
        simulated / "data.csv",
        "--tool",
        "tool0",
        "--validate",
        bad,
        "-o",
        out,
        "--report",
        tmp_path / "r.json",
    )
    assert code == 1 and out.read_text() == "previous" and not (tmp_path / "r.json").exists()


def test_usage_errors_exit_2_and_help_exits_0(capsys):
    assert main(["calibrate"]) == 2
    assert "usage" in capsys.readouterr().err
    assert main(["--help"]) == 0
    assert "simulate" in capsys.readouterr().out
    assert main(["calibrate", "--help"]) == 0
    assert "examples:" in capsys.readouterr().out


def test_console_script_runs():
    done = subprocess.run(
        [sys.executable, "-m", "modcal_pin.cli", "--help"], capture_output=True, text=True
    )
    assert done.returncode == 0 and "calibrate" in done.stdout


def test_evaluate_scores_the_truth_at_the_noise_floor(simulated, capsys):
    code, out, _ = run(
        capsys,
        "evaluate",
        simulated / "truth.urdf",
        simulated / "valid.csv",
        "--tool",
        "tool0",
        "--json",
    )
    stats = json.loads(out)
    assert code == 0 and stats["n"] == 60
    assert 0.5 * np.sqrt(3) * 0.05e-3 < stats["rms_position_m"] < 1.5 * np.sqrt(3) * 0.05e-3
    code, out, _ = run(capsys, "evaluate", "ur10", simulated / "valid.csv", "--tool", "tool0")
    assert code == 0 and "RMS position error" in out


EXAMPLES = __import__("pathlib").Path(__file__).parent.parent / "examples"


def test_aim2urdf_and_an_aim_file_as_robot(tmp_path, capsys):
    code, out, _ = run(
        capsys, "aim2urdf", EXAMPLES / "paper_figure5.yaml", "-o", tmp_path / "f5.urdf"
    )
    assert code == 0 and "v1_ee, v6_ee, v7_ee" in out
    leaves = "v1_ee,v6_ee,v7_ee"
    code, _, _ = run(
        capsys,
        "simulate",
        EXAMPLES / "paper_figure5.yaml",
        "--tool",
        leaves,
        "--poses",
        "30",
        "--noise-mm",
        "0",
        "--noise-mrad",
        "0",
        "--truth-out",
        tmp_path / "t.urdf",
        "-o",
        tmp_path / "d.csv",
    )
    assert code == 0 and set(read_csv(tmp_path / "d.csv").frames) == set(leaves.split(","))
    code, out, _ = run(
        capsys,
        "calibrate",
        tmp_path / "f5.urdf",
        tmp_path / "d.csv",
        "--tool",
        leaves,
        "--no-prior",
        "--report",
        tmp_path / "r.json",
        "-o",
        tmp_path / "c.urdf",
    )
    report = json.loads((tmp_path / "r.json").read_text())
    assert code == 0 and report["calibration"]["after"]["rms_position_m"] < 1e-9
    code, _, err = run(capsys, "aim2urdf", tmp_path / "missing.yaml", "-o", tmp_path / "x.urdf")
    assert code == 1 and "missing.yaml" in err


def test_in_place_calibration_only_when_asked(simulated, tmp_path, capsys):
    robot = tmp_path / "robot.urdf"
    robot.write_text(arm("ur10").source_urdf)
    truth = from_urdf_file(simulated / "truth.urdf", ["tool0"])
    original = robot.read_text()
    code, _, err = run(
        capsys,
        "calibrate",
        robot,
        simulated / "data.csv",
        "--tool",
        "tool0",
        "--in-place",
        "-o",
        "x.urdf",
    )
    assert code == 1 and "cannot be combined" in err and robot.read_text() == original
    code, _, err = run(
        capsys, "calibrate", "ur10", simulated / "data.csv", "--tool", "tool0", "--in-place"
    )
    assert code == 1 and "needs ROBOT to be a URDF file" in err
    code, _, _ = run(
        capsys,
        "calibrate",
        robot,
        simulated / "data.csv",
        "--tool",
        "tool0",
        "--in-place",
        "--known-base",
        "--known-marker",
    )
    assert code == 0 and robot.read_text() != original
    q = np.random.default_rng(1).uniform(-3, 3, (20, 6))
    updated = from_urdf_file(robot, ["tool0"]).frame_placements(q)[:, :3, 3]
    assert np.max(np.linalg.norm(updated - truth.frame_placements(q)[:, :3, 3], axis=1)) < 2e-4


def test_a_failing_output_leaves_no_output_behind(simulated, tmp_path, capsys):
    """Outputs are checked before any work: one unwritable output means none is written."""
    data, missing = simulated / "data.csv", tmp_path / "no"
    cases = [
        (
            (
                "calibrate",
                "ur10",
                data,
                "--tool",
                "tool0",
                "-o",
                tmp_path / "c.urdf",
                "--report",
                missing / "r.json",
            ),
            "folder",
            [tmp_path / "c.urdf"],
        ),
        (
            (
                "calibrate",
                "ur10",
                data,
                "--tool",
                "tool0",
                "-o",
                tmp_path / "c.urdf",
                "--overlay",
                missing / "o.yaml",
            ),
            "folder",
            [tmp_path / "c.urdf"],
        ),
        (
            (
                "calibrate",
                "ur10",
                data,
                "--tool",
                "tool0",
                "-o",
                tmp_path / "same.out",
                "--report",
                tmp_path / "same.out",
            ),
            "are the same file",
            [tmp_path / "same.out"],
        ),
        (
            (
                "simulate",
                "ur10",
                "--tool",
                "tool0",
                "--poses",
                "10",
                "-o",
                tmp_path / "s.csv",
                "--truth-out",
                tmp_path / "no" / "t.urdf",
            ),
            "folder",
            [tmp_path / "s.csv"],
        ),
        (
            (
                "view",
                "ur10",
                "--tool",
                "tool0",
                "--html",
                tmp_path / "v.html",
                "--png",
                tmp_path / "no" / "v.png",
            ),
            "folder",
            [tmp_path / "v.html"],
        ),
    ]
    for argv, message, absent in cases:
        code, _, err = run(capsys, *argv)
        assert code == 1 and message in err and err.count("\n") == 1, (argv, err)
        assert not any(p.exists() for p in absent), argv


def test_a_frame_on_the_root_link_is_refused_by_name(tmp_path, capsys):
    code, _, err = run(
        capsys,
        "simulate",
        "panda",
        "--tool",
        "panda_link0",
        "--poses",
        "10",
        "-o",
        tmp_path / "b.csv",
    )
    assert code == 1 and "'panda_link0'" in err and "root link" in err and err.count("\n") == 1


def test_a_closed_stdout_pipe_ends_quietly():
    """``modcal frames ur10 | head -0``: the reader is gone before modcal prints; no traceback, no
    "internal error", exit 141 (128 + SIGPIPE, as for a Unix tool ended by it)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "modcal_pin.cli", "frames", "ur10"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    process.stdout.close()
    err = process.stderr.read()
    assert process.wait(timeout=60) == 141 and err == "", err
