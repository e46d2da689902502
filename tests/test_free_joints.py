"""Robots as URDFs really come: joints without real stops (xacro's +-999999 for a mobile base),
locked joints (--lock) and mimic joints."""

import json

import numpy as np
import pytest

from modcal_pin.cli import main
from modcal_pin.measurements.probe import random_configurations, sampling_limits
from modcal_pin.robot.loading import from_urdf_text


def limit(lower, upper):
    return f'<limit effort="1" velocity="1" lower="{lower}" upper="{upper}"/>'


def joint(name, kind, parent, child, axis="0 0 1", xyz="0 0 0.1", rpy="0 0 0", extra=""):
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{extra}</joint>'
    )


def mobile_arm(base_limit=999999.0) -> str:
    """A mobile base (x, y prismatic, a yaw joint, all +-``base_limit``) carrying a 3-joint arm."""
    links = ["world", "bx", "by", "base", "l1", "l2", "l3", "tool"]
    return (
        '<robot name="mobile">'
        + "".join(f'<link name="{n}"/>' for n in links)
        + joint(
            "base_x",
            "prismatic",
            "world",
            "bx",
            "1 0 0",
            "0 0 0",
            extra=limit(-base_limit, base_limit),
        )
        + joint(
            "base_y",
            "prismatic",
            "bx",
            "by",
            "0 1 0",
            "0 0 0",
            extra=limit(-base_limit, base_limit),
        )
        + joint(
            "base_yaw",
            "revolute",
            "by",
            "base",
            "0 0 1",
            "0 0 0",
            extra=limit(-base_limit, base_limit),
        )
        + joint("j1", "revolute", "base", "l1", "0 0 1", "0 0 0.3", extra=limit(-2.5, 2.5))
        + joint("j2", "revolute", "l1", "l2", "0 1 0", "0.05 0 0.2", extra=limit(-1.5, 1.5))
        + joint("j3", "revolute", "l2", "l3", "0 1 0", "0.3 0 0", extra=limit(0.2, 999999))
        + joint("tool_joint", "fixed", "l3", "tool", xyz="0.2 0 0.02")
        + "</robot>"
    )


def test_joints_without_real_stops_are_drawn_in_a_free_range():
    model = from_urdf_text(mobile_arm(), ["tool"])
    lo, hi = sampling_limits(model)
    assert model.joints == ("base_x", "base_y", "base_yaw", "j1", "j2", "j3")
    assert np.allclose(lo, [-1, -1, -np.pi, -2.5, -1.5, 0.2]) and np.allclose(
        hi, [1, 1, np.pi, 2.5, 1.5, np.pi]
    )
    q = random_configurations(model, 2000, np.random.default_rng(0))
    assert np.all((q >= lo) & (q <= hi)) and np.all(q.max(axis=0) - q.min(axis=0) > 0.9 * (hi - lo))
    # a lower stop beyond the free range's upper end keeps the free range's width above it
    text = mobile_arm().replace('lower="0.2" upper="999999"', 'lower="4.0" upper="999999"')
    lo, hi = sampling_limits(from_urdf_text(text, ["tool"]))
    assert (lo[5], hi[5]) == (4.0, 4.0 + 2 * np.pi)
    # real limits are kept as they are, and URDF's default lower = upper = 0 means no stop
    real = from_urdf_text(mobile_arm(0.5), ["tool"])
    assert np.allclose(sampling_limits(real)[0][:3], [-0.5, -0.5, -0.5])
    assert np.allclose(
        sampling_limits(from_urdf_text(mobile_arm(0.0), ["tool"]))[1][:3], [1, 1, np.pi]
    )


def test_simulate_select_poses_and_calibrate_a_robot_with_huge_limits(tmp_path, capsys):
    (tmp_path / "mobile.urdf").write_text(mobile_arm())
    robot = str(tmp_path / "mobile.urdf")
    assert (
        main(
            [
                "simulate",
                robot,
                "--tool",
                "tool",
                "--poses",
                "40",
                "--seed",
                "1",
                "--error-mm",
                "1",
                "--error-mrad",
                "1",
                "--noise-mm",
                "0",
                "--noise-mrad",
                "0",
                "-o",
                str(tmp_path / "data.csv"),
            ]
        )
        == 0
    ), capsys.readouterr().err
    assert (
        main(
            [
                "select-poses",
                robot,
                "--tool",
                "tool",
                "--choose",
                "12",
                "--candidates",
                "300",
                "-o",
                str(tmp_path / "poses.csv"),
            ]
        )
        == 0
    ), capsys.readouterr().err
    assert (
        main(
            [
                "calibrate",
                robot,
                str(tmp_path / "data.csv"),
                "--tool",
                "tool",
                "--noise-mm",
                "0.01",
                "--report",
                str(tmp_path / "r.json"),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "degrees" not in err, err
    report = json.loads((tmp_path / "r.json").read_text())
    assert (
        report["calibration"]["after"]["rms_position_m"] < 1e-6
    )  # noise-free data: fitted exactly


def gripper_on_a_planar_base(root="planar") -> str:
    """A planar (or floating) root, a revolute joint, a prismatic finger and a tool on the
    finger."""
    links = ["world", "base", "l1", "f1", "tool"]
    return (
        '<robot name="cart">'
        + "".join(f'<link name="{n}"/>' for n in links)
        + joint("root", root, "world", "base", xyz="0 0 0.1")
        + joint("j1", "revolute", "base", "l1", "0 1 0", "0.1 0 0.3", "0 0 0.2", extra=limit(-2, 2))
        + joint("finger", "prismatic", "l1", "f1", "1 0 0", "0.3 0 0", extra=limit(0, 0.04))
        + joint("tool_joint", "fixed", "f1", "tool", xyz="0.05 0 0.01", rpy="0.1 0 0")
        + "</robot>"
    )


def full_pose(text, q_root, finger, j1, frame="tool"):
    """The frame's pose in the unlocked Pinocchio model at these joint values (Pinocchio's q)."""
    import pinocchio as pin

    model = pin.buildModelFromXML(text)
    q = np.concatenate([q_root, [j1, finger]])
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    return pin.updateFramePlacement(model, data, model.getFrameId(frame)).homogeneous


@pytest.mark.parametrize(
    "root, values, q_root",
    [
        ("planar", (0.5, 0.2, 0.3), [0.5, 0.2, np.cos(0.3), np.sin(0.3)]),
        ("floating", (0.5, 0.2, 0.1, 0.3, -0.2, 1.0), None),
    ],
)
def test_locked_joints_hold_their_value_and_leave_the_urdf_as_it_was(root, values, q_root):
    import pinocchio as pin

    from modcal_pin.engine.error_geometry import ErrorParameters, apply_errors
    from modcal_pin.engine.error_model import error_layout
    from modcal_pin.output.export import export_urdf

    text = gripper_on_a_planar_base(root)
    if q_root is None:
        q_root = [*values[:3], *pin.Quaternion(pin.rpy.rpyToMatrix(*values[3:])).coeffs()]
    lock = {"root": values, "finger": (0.02,)}
    model = from_urdf_text(text, ["tool"], lock=lock)
    assert model.joints == ("j1",) and dict(model.locked) == {"root": values, "finger": (0.02,)}
    for j1 in (-1.0, 0.4):
        assert np.allclose(
            model.frame_placements([[j1]])[0], full_pose(text, q_root, 0.02, j1), atol=1e-12
        )
    layout = error_layout(model)
    assert [b.name for b in layout.blocks] == ["j1", "tool_joint"]
    calibrated = apply_errors(
        model, ErrorParameters(layout, np.random.default_rng(4).normal(0, 1e-3, layout.size))
    )
    written = export_urdf(model, calibrated, layout)
    assert (
        f'type="{root}"' in written and 'name="finger" type="prismatic"' in written
    )  # still movable in the file
    reloaded = from_urdf_text(written, ["tool"], lock=lock)
    q = np.random.default_rng(5).uniform(-2, 2, (10, 1))
    assert np.allclose(reloaded.frame_placements(q), calibrated.frame_placements(q), atol=1e-12)
    assert export_urdf(model, model, layout) == text
    # a frame on the link of a locked joint gets no tool block (its origin is not that frame's
    # placement)
    assert [b.name for b in error_layout(from_urdf_text(text, ["f1"], lock=lock)).blocks] == ["j1"]


def test_frames_of_a_planar_robot_need_its_root_locked(tmp_path, capsys):
    (tmp_path / "cart.urdf").write_text(gripper_on_a_planar_base())
    assert main(["frames", str(tmp_path / "cart.urdf")]) == 1
    err = capsys.readouterr().err
    assert (
        err.count("\n") == 1 and "'root' (JointModelPlanar)" in err and "--lock root=VALUES" in err
    )
    assert (
        main(["frames", str(tmp_path / "cart.urdf"), "--lock", "root=0,0,0", "--lock", "finger"])
        == 0
    )
    out = capsys.readouterr().out
    assert "j1 (revolute): l1" in out and "tool" in out and "finger (" not in out


@pytest.mark.parametrize(
    "lock, message",
    [
        (
            ["wheel=0"],
            "cannot lock 'wheel': not a movable joint of .*cart.urdf "
            ".*movable joints: root, j1, finger",
        ),
        (
            ["tool_joint=0"],
            "cannot lock 'tool_joint': not a movable joint .*fixed joints are fixed already",
        ),
        (
            ["root=0,0,0", "finger=0.1"],
            r"lock finger=0.1: outside the joint's limits \[0, 0.04\] \(m\)",
        ),
        (["root=0,0,0", "j1=-3"], r"lock j1=-3: outside the joint's limits \[-2, 2\] \(rad\)"),
        (["root=1,2"], r"lock root=1,2: a Planar joint takes x, y, theta \(m, m, rad\)"),
        (["root=a,b,c"], "lock 'root=a,b,c': give JOINT=VALUE"),
        (["root=0,0,0", "root=1,0,0"], "joint 'root' is locked twice"),
    ],
)
def test_bad_locks_are_one_line_errors(lock, message, tmp_path, capsys):
    import re

    (tmp_path / "cart.urdf").write_text(gripper_on_a_planar_base())
    argv = ["frames", str(tmp_path / "cart.urdf")]
    for item in lock:
        argv += ["--lock", item]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(message, err), err


def mimic_arm(mimic='<mimic joint="j2" multiplier="-0.5" offset="0.1"/>') -> str:
    """j3 follows j2 (on the chain of the tool); finger fb follows finger fa (off the chain of
    tip_b)."""
    links = ["base", "l1", "l2", "l3", "tool", "la", "lb", "tip_b"]
    return (
        '<robot name="linkage">'
        + "".join(f'<link name="{n}"/>' for n in links)
        + joint("j1", "revolute", "base", "l1", "0 0 1", "0 0 0.2", extra=limit(-3, 3))
        + joint("j2", "revolute", "l1", "l2", "0 1 0", "0 0.05 0.3", extra=limit(-2, 2))
        + joint("j3", "revolute", "l2", "l3", "0 1 0", "0.3 0 0", extra=limit(-2, 2) + mimic)
        + joint("tool_joint", "fixed", "l3", "tool", xyz="0.2 0 0.03")
        + joint("fa", "prismatic", "l1", "la", "1 0 0", "0 0.1 0.4", extra=limit(0, 0.05))
        + joint(
            "fb",
            "prismatic",
            "l1",
            "lb",
            "1 0 0",
            "0 -0.1 0.4",
            extra=limit(-0.05, 0) + '<mimic joint="fa" multiplier="-1"/>',
        )
        + joint("tip_joint", "fixed", "lb", "tip_b", xyz="0.02 0 0")
        + "</robot>"
    )


def test_mimic_joints_follow_their_leaders():
    from modcal_pin.measurements.joint_values import data_values
    from modcal_pin.measurements.measurement_set import MeasurementSet

    model = from_urdf_text(mimic_arm(), ["tool"])
    assert model.joints == ("j1", "j2", "j3") and model.mimic == (
        ("j3", "j2", -0.5, 0.1),
        ("fb", "fa", -1.0, 0.0),
    )
    q = random_configurations(model, 50, np.random.default_rng(6))
    assert np.array_equal(q[:, 2], -0.5 * q[:, 1] + 0.1) and np.ptp(q[:, 1]) > 2
    data = MeasurementSet(("j2", "j1"), q[:, [1, 0]], np.zeros((50, 3)))  # no column for j3
    assert np.array_equal(data_values(model, data), q)
    with_own = MeasurementSet(("j1", "j2", "j3"), q + [0, 0, 0.01], np.zeros((50, 3)))
    assert np.array_equal(
        data_values(model, with_own), q + [0, 0, 0.01]
    )  # a reading of its own is used
    # a follower whose leader is off the chain takes the leader's column
    tip = from_urdf_text(mimic_arm(), ["tip_b"])
    assert tip.joints == ("j1", "fb")
    values = data_values(tip, MeasurementSet(("j1", "fa"), [[0.3, 0.02]], np.zeros((1, 3))))
    assert np.array_equal(values, [[0.3, -0.02]])
    with pytest.raises(KeyError, match=r"lack the joint column\(s\) \['fb \(or its leader fa\)'\]"):
        data_values(tip, MeasurementSet(("j1",), [[0.3]], np.zeros((1, 3))))


def test_mimic_joints_need_no_column_on_the_command_line(tmp_path, capsys):
    from modcal_pin.measurements.configuration_files import read_configurations

    (tmp_path / "arm.urdf").write_text(mimic_arm())
    robot = str(tmp_path / "arm.urdf")
    assert (
        main(
            [
                "simulate",
                robot,
                "--tool",
                "tool",
                "--poses",
                "30",
                "--seed",
                "2",
                "--noise-mm",
                "0",
                "--noise-mrad",
                "0",
                "--error-mm",
                "0",
                "--error-mrad",
                "0",
                "--offset-mrad",
                "0",
                "-o",
                str(tmp_path / "full.csv"),
            ]
        )
        == 0
    )
    lines = (tmp_path / "full.csv").read_text().splitlines()
    column = lines[0].split(",").index("j3")
    (tmp_path / "data.csv").write_text(
        "\n".join(
            ",".join(c for k, c in enumerate(line.split(",")) if k != column) for line in lines
        )
        + "\n"
    )
    assert (
        main(
            [
                "calibrate",
                robot,
                str(tmp_path / "data.csv"),
                "--tool",
                "tool",
                "--noise-mm",
                "0.01",
                "--report",
                str(tmp_path / "r.json"),
            ]
        )
        == 0
    ), capsys.readouterr().err
    report = json.loads((tmp_path / "r.json").read_text())
    assert (
        report["calibration"]["before"]["rms_position_m"] < 1e-9
    )  # the nominal robot, followed exactly
    model = from_urdf_text(mimic_arm(), ["tool"])
    values = read_configurations(tmp_path / "data.csv", model)
    assert np.allclose(values[:, 2], -0.5 * values[:, 1] + 0.1, rtol=0, atol=1e-15)
    (tmp_path / "plain.urdf").write_text(mimic_arm(mimic=""))  # without <mimic>: j3 needs a column
    assert (
        main(
            [
                "calibrate",
                str(tmp_path / "plain.urdf"),
                str(tmp_path / "data.csv"),
                "--tool",
                "tool",
            ]
        )
        == 1
    )
    assert "lack the joint column(s) ['j3']" in capsys.readouterr().err


def test_a_mimic_of_no_joint_is_refused():
    with pytest.raises(
        ValueError, match=r"joint 'j3' has <mimic joint='nope' .*it must name another joint"
    ):
        from_urdf_text(mimic_arm('<mimic joint="nope"/>'), ["tool"])
