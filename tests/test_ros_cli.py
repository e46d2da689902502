"""The ROS outputs on the command line: a xacro robot in, the UR kinematics file and xacro overlay
out, the export command, and the one-line refusals that write nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_ros_xacro import ARM_XACRO, UR_XACRO, assert_same_fk, frames_at

from modcal_pin.cli import main
from modcal_pin.ros.ur_kinematics import read_ur_kinematics
from modcal_pin.ros.xacro_input import expand_xacro
from modcal_pin.testing import assert_se3_close

FACTORY = Path(UR_XACRO).parent.parent / "config" / "ur5e" / "default_kinematics.yaml"


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def ur5e(tmp_path_factory):
    """A UR5e-style xacro calibrated from simulated poses, with every ROS output written."""
    folder = tmp_path_factory.mktemp("ur5e")
    assert (
        main(
            [
                "simulate",
                str(UR_XACRO),
                "ur_type:=ur5e",
                "--tool",
                "tool0",
                "--poses",
                "60",
                "--seed",
                "4",
                "-o",
                str(folder / "data.csv"),
            ]
        )
        == 0
    )
    return folder


def test_calibrate_a_xacro_writes_the_expanded_urdf_the_ur_file_and_the_overlay(ur5e, capsys):
    code, out, err = run(
        capsys,
        "calibrate",
        UR_XACRO,
        "ur_type:=ur5e",
        ur5e / "data.csv",
        "--tool",
        "tool0",
        "--known-base",
        "--known-marker",
        "-o",
        ur5e / "cal.urdf",
        "--report",
        ur5e / "report.json",
        "--ur-kinematics",
        ur5e / "kinematics.yaml",
        "--xacro-overlay",
        ur5e / "overlay.yaml",
        "--overlay",
        ur5e / "ur_overlay.yaml",
    )
    assert code == 0, err
    assert "NOT in the kinematics file: joint 'flange-tool0'" in err and "TCP" in err
    text = (ur5e / "kinematics.yaml").read_text()
    assert (
        "# NOT in the kinematics file: joint 'flange-tool0'" in text
        and "ur_robot_driver will log" in text
    )
    calibrated = (ur5e / "cal.urdf").read_text()
    assert "xacro:" not in calibrated and 'name="shoulder_pan_joint"' in calibrated
    report = json.loads((ur5e / "report.json").read_text())
    [tcp] = report["ur_kinematics"]["tcp_offset"]
    assert (
        tcp["joint"] == "flange-tool0"
        and len(tcp["std"]) == 6
        and report["ur_kinematics"]["base_offset"] == []
    )
    assert len(report["ik_structure"]) == 8 and "analytic IK:" in err
    assert {r["relation"] for r in report["ik_structure"]} == {
        "parallel",
        "intersecting",
        "perpendicular",
    }
    regenerated = expand_xacro(
        UR_XACRO, {"ur_type": "ur5e", "kinematics_params": str(ur5e / "kinematics.yaml")}
    )
    assert_same_fk(calibrated, regenerated, n=10, skip=("tool0",))
    _, digest = read_ur_kinematics(ur5e / "kinematics.yaml")
    assert digest == report["calibration_hash"]


def test_the_factory_files_hash_is_carried(ur5e, tmp_path, capsys):
    code, _, err = run(
        capsys,
        "calibrate",
        UR_XACRO,
        "ur_type:=ur5e",
        ur5e / "data.csv",
        "--tool",
        "tool0",
        "--known-base",
        "--known-marker",
        "--ur-kinematics",
        tmp_path / "k.yaml",
        "--ur-kinematics-in",
        FACTORY,
    )
    assert code == 0, err
    assert read_ur_kinematics(tmp_path / "k.yaml")[1] == "dh_ur5e_nominal"
    assert "hash carried from" in (tmp_path / "k.yaml").read_text()
    code, _, err = run(
        capsys,
        "calibrate",
        UR_XACRO,
        "ur_type:=ur10e",
        ur5e / "data.csv",
        "--tool",
        "tool0",
        "--known-base",
        "--known-marker",
        "--ur-kinematics",
        tmp_path / "k10.yaml",
        "--ur-kinematics-in",
        FACTORY,
        "--accept-misfit",
    )  # ur5e data on a ur10e: no calibration
    assert (
        code == 0 and "are not those of" in err
    )  # a ur5e factory file for a ur10e URDF: said, hash kept


def test_export_gives_what_calibrate_wrote(ur5e, tmp_path, capsys):
    for source in ("report.json", "ur_overlay.yaml", "overlay.yaml"):
        out = tmp_path / f"k_{source}.yaml"
        code, _, err = run(
            capsys,
            "export",
            UR_XACRO,
            "ur_type:=ur5e",
            ur5e / source,
            "--format",
            "ur-kinematics",
            "-o",
            out,
        )
        assert code == 0, err
        if source == "report.json":
            assert out.read_text() == (ur5e / "kinematics.yaml").read_text()
        ours, theirs = read_ur_kinematics(out)[0], read_ur_kinematics(ur5e / "kinematics.yaml")[0]
        for section, T in ours.items():
            assert_se3_close(T, theirs[section], 1e-12, 1e-12, msg=f"{source}: {section}")
    code, _, err = run(
        capsys,
        "export",
        UR_XACRO,
        "ur_type:=ur5e",
        ur5e / "report.json",
        "--format",
        "xacro-overlay",
        "-o",
        tmp_path / "o.yaml",
    )
    assert code == 0 and (tmp_path / "o.yaml").read_text() == (ur5e / "overlay.yaml").read_text()


def test_a_tf_prefix_is_recognised(tmp_path, capsys):
    xacro = [UR_XACRO, "ur_type:=ur3e", "tf_prefix:=left_"]
    assert (
        run(
            capsys,
            "simulate",
            *xacro,
            "--tool",
            "left_tool0",
            "--poses",
            "40",
            "-o",
            tmp_path / "d.csv",
        )[0]
        == 0
    )
    code, _, err = run(
        capsys,
        "calibrate",
        *xacro,
        tmp_path / "d.csv",
        "--tool",
        "left_tool0",
        "--known-base",
        "--known-marker",
        "--no-tool-block",
        "-o",
        tmp_path / "c.urdf",
        "--ur-kinematics",
        tmp_path / "k.yaml",
    )
    assert code == 0 and "NOT in the kinematics file" not in err
    regenerated = expand_xacro(
        UR_XACRO,
        {"ur_type": "ur3e", "tf_prefix": "left_", "kinematics_params": str(tmp_path / "k.yaml")},
    )
    links = assert_same_fk((tmp_path / "c.urdf").read_text(), regenerated, n=10)
    assert "left_tool0" in links


def test_bad_ros_inputs_exit_1_with_one_line_and_write_nothing(ur5e, tmp_path, capsys):
    outputs = [tmp_path / name for name in ("c.urdf", "r.json", "k.yaml", "o.yaml")]
    write_all = [
        "-o",
        outputs[0],
        "--report",
        outputs[1],
        "--ur-kinematics",
        outputs[2],
        "--xacro-overlay",
        outputs[3],
    ]
    assert (
        main(
            [
                "simulate",
                str(ARM_XACRO),
                "--tool",
                "tcp",
                "--poses",
                "30",
                "-o",
                str(tmp_path / "arm.csv"),
            ]
        )
        == 0
    )
    arm_overlay = tmp_path / "arm_overlay.yaml"
    assert (
        main(
            [
                "calibrate",
                str(ARM_XACRO),
                str(tmp_path / "arm.csv"),
                "--tool",
                "tcp",
                "--known-base",
                "--known-marker",
                "--xacro-overlay",
                str(arm_overlay),
            ]
        )
        == 0
    )
    capsys.readouterr()
    factory_copy = tmp_path / "factory.yaml"
    factory_copy.write_text(FACTORY.read_text())
    cases = {
        "not a ur_description UR arm (no joint named [prefix]shoulder_pan_joint)": [
            "calibrate",
            ARM_XACRO,
            tmp_path / "arm.csv",
            "--tool",
            "tcp",
            *write_all,
        ],
        "not a ur_description UR arm (joint 'shoulder_pan_joint' links 'base_link' -> 'shoulder_link'": [
            "calibrate",
            "ur10",
            ur5e / "data.csv",
            "--tool",
            "tool0",
            *write_all,
        ],
        "not a UR kinematics file": [
            "calibrate",
            UR_XACRO,
            ur5e / "data.csv",
            "--tool",
            "tool0",
            *write_all,
            "--ur-kinematics-in",
            arm_overlay,
        ],
        "--ur-kinematics-in is the robot's factory kinematics file: it needs --ur-kinematics": [
            "calibrate",
            UR_XACRO,
            ur5e / "data.csv",
            "--tool",
            "tool0",
            "-o",
            outputs[0],
            "--ur-kinematics-in",
            FACTORY,
        ],
        "the calibration sets joints the robot 'ur_style' lacks: pan, lift, elbow, wrist, tool_mount": [
            "export",
            UR_XACRO,
            arm_overlay,
            "--format",
            "xacro-overlay",
            "-o",
            outputs[3],
        ],
        "lacks": ["export", UR_XACRO, arm_overlay, "--format", "ur-kinematics", "-o", outputs[2]],
        "name:=value arguments are for a .xacro ROBOT": [
            "calibrate",
            "ur10",
            "ur_type:=ur5e",
            ur5e / "data.csv",
            "--tool",
            "tool0",
            *write_all,
        ],
        "xacro could not expand": [
            "calibrate",
            UR_XACRO,
            "ur_type:=ur4",
            ur5e / "data.csv",
            "--tool",
            "tool0",
            *write_all,
        ],
        "is also an input file": [
            "calibrate",
            UR_XACRO,
            f"kinematics_params:={factory_copy}",
            ur5e / "data.csv",
            "--tool",
            "tool0",
            "--ur-kinematics",
            factory_copy,
            "-o",
            outputs[0],
        ],
    }
    for message, argv in cases.items():
        code, out, err = run(capsys, *argv)
        assert code == 1 and message in err and err.count("\n") == 1, (message, err)
        assert not any(p.exists() for p in outputs), message
    assert factory_copy.read_text() == FACTORY.read_text()


def test_find_resolves_in_the_package_dirs(tmp_path, capsys):
    """$(find PKG) without ROS: the --package-dir folders (a folder named PKG, or one holding it)."""
    robot = tmp_path / "cell.urdf.xacro"
    robot.write_text(
        '<robot xmlns:xacro="http://wiki.ros.org/xacro" name="cell">'
        '<xacro:include filename="$(find ur_style)/urdf/ur_style_macro.xacro"/><link name="world"/>'
        '<xacro:ur_style_arm prefix="" parent="world" '
        'kinematics_file="$(find ur_style)/config/ur16e/default_kinematics.yaml">'
        '<origin xyz="1 2 0" rpy="0 0 0.5"/></xacro:ur_style_arm></robot>'
    )
    package_root = Path(UR_XACRO).parent.parent.parent
    code, out, err = run(capsys, "frames", robot, "--package-dir", package_root)
    assert code == 0 and "wrist_3_joint" in out, err
    code, out, err = run(capsys, "frames", robot, "--package-dir", tmp_path)
    assert code == 1 and "$(find ur_style)" in err and err.count("\n") == 1
    frames = frames_at(expand_xacro(robot, package_dirs=[package_root]), np.zeros(6))
    assert frames["base_link"][:3, 3].tolist() == [1.0, 2.0, 0.0]


def test_export_without_a_calibration_writes_the_nominal_origins(tmp_path, capsys):
    code, out, err = run(
        capsys, "export", ARM_XACRO, "--format", "xacro-overlay", "-o", tmp_path / "nominal.yaml"
    )
    assert code == 0 and "the nominal robot" in out, err
    regenerated = expand_xacro(ARM_XACRO, {"origins": str(tmp_path / "nominal.yaml")})
    assert len(assert_same_fk(expand_xacro(ARM_XACRO), regenerated, n=3)) == 7
    code, _, err = run(
        capsys,
        "export",
        UR_XACRO,
        "ur_type:=ur16e",
        "--format",
        "ur-kinematics",
        "-o",
        tmp_path / "k.yaml",
    )
    assert code == 0, err
    ours, _ = read_ur_kinematics(tmp_path / "k.yaml")
    factory, _ = read_ur_kinematics(
        Path(UR_XACRO).parent.parent / "config" / "ur16e" / "default_kinematics.yaml"
    )
    for section, T in ours.items():
        assert_se3_close(T, factory[section], 1e-15, 1e-15, msg=section)


def test_the_library_points_a_xacro_to_load_xacro():
    from modcal_pin.exceptions import ModcalError
    from modcal_pin.robot.loading import load_model
    from modcal_pin.ros.xacro_input import load_xacro

    with pytest.raises(
        ModcalError, match="is a xacro file: expand it with modcal_pin.ros.xacro_input.load_xacro"
    ):
        load_model(str(ARM_XACRO), ["tcp"])
    assert load_xacro(ARM_XACRO, ["tcp"]).joints == ("pan", "lift", "elbow", "wrist")


@pytest.mark.slow
def test_the_ros_figures_example():
    import re
    import subprocess
    import sys

    script = Path(__file__).parent.parent / "examples" / "ros_figures.py"
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    gaps = re.findall(r"13 links x 50 configurations: ([\d.e+-]+) m, ([\d.e+-]+) rad", done.stdout)
    assert len(gaps) == 4 and max(float(g) for pair in gaps for g in pair) < 1e-9
    within = [int(p) for p in re.findall(r"(\d+) % within 3 std", done.stdout)]
    assert len(within) == 2 and min(within) >= 95


def test_a_xacro_by_another_name_is_named_as_xacro(tmp_path, capsys):
    disguised = tmp_path / "arm.urdf"
    disguised.write_text(ARM_XACRO.read_text())
    code, _, err = run(capsys, "frames", disguised)
    assert (
        code == 1
        and "looks like xacro: name it .xacro, or expand it first" in err
        and err.count("\n") == 1
    )
