"""Robots as URDFs really come: joints without real stops (xacro's +-999999 for a mobile base),
locked joints (--lock) and mimic joints."""

import json

import numpy as np

from modcal_pin.cli import main
from modcal_pin.loading import from_urdf_text
from modcal_pin.simulate import random_configurations, sampling_limits


def limit(lower, upper):
    return f'<limit effort="1" velocity="1" lower="{lower}" upper="{upper}"/>'


def joint(name, kind, parent, child, axis="0 0 1", xyz="0 0 0.1", rpy="0 0 0", extra=""):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{extra}</joint>')


def mobile_arm(base_limit=999999.0) -> str:
    """A mobile base (x, y prismatic, a yaw joint, all +-``base_limit``) carrying a 3-joint arm."""
    links = ["world", "bx", "by", "base", "l1", "l2", "l3", "tool"]
    return ('<robot name="mobile">' + "".join(f'<link name="{n}"/>' for n in links)
            + joint("base_x", "prismatic", "world", "bx", "1 0 0", "0 0 0", extra=limit(-base_limit, base_limit))
            + joint("base_y", "prismatic", "bx", "by", "0 1 0", "0 0 0", extra=limit(-base_limit, base_limit))
            + joint("base_yaw", "revolute", "by", "base", "0 0 1", "0 0 0", extra=limit(-base_limit, base_limit))
            + joint("j1", "revolute", "base", "l1", "0 0 1", "0 0 0.3", extra=limit(-2.5, 2.5))
            + joint("j2", "revolute", "l1", "l2", "0 1 0", "0.05 0 0.2", extra=limit(-1.5, 1.5))
            + joint("j3", "revolute", "l2", "l3", "0 1 0", "0.3 0 0", extra=limit(0.2, 999999))
            + joint("tool_joint", "fixed", "l3", "tool", xyz="0.2 0 0.02") + "</robot>")


def test_joints_without_real_stops_are_drawn_in_a_free_range():
    model = from_urdf_text(mobile_arm(), ["tool"])
    lo, hi = sampling_limits(model)
    assert model.joints == ("base_x", "base_y", "base_yaw", "j1", "j2", "j3")
    assert np.allclose(lo, [-1, -1, -np.pi, -2.5, -1.5, 0.2]) and np.allclose(hi, [1, 1, np.pi, 2.5, 1.5, np.pi])
    q = random_configurations(model, 2000, np.random.default_rng(0))
    assert np.all((q >= lo) & (q <= hi)) and np.all(q.max(axis=0) - q.min(axis=0) > 0.9 * (hi - lo))
    # a lower stop beyond the free range's upper end keeps the free range's width above it
    text = mobile_arm().replace('lower="0.2" upper="999999"', 'lower="4.0" upper="999999"')
    lo, hi = sampling_limits(from_urdf_text(text, ["tool"]))
    assert (lo[5], hi[5]) == (4.0, 4.0 + 2 * np.pi)
    # real limits are kept as they are, and URDF's default lower = upper = 0 means no stop
    real = from_urdf_text(mobile_arm(0.5), ["tool"])
    assert np.allclose(sampling_limits(real)[0][:3], [-0.5, -0.5, -0.5])
    assert np.allclose(sampling_limits(from_urdf_text(mobile_arm(0.0), ["tool"]))[1][:3], [1, 1, np.pi])


def test_simulate_select_poses_and_calibrate_a_robot_with_huge_limits(tmp_path, capsys):
    (tmp_path / "mobile.urdf").write_text(mobile_arm())
    robot = str(tmp_path / "mobile.urdf")
    assert main(["simulate", robot, "--tool", "tool", "--poses", "40", "--seed", "1", "--error-mm", "1",
                 "--error-mrad", "1", "--noise-mm", "0", "--noise-mrad", "0", "-o", str(tmp_path / "data.csv")]) == 0, \
        capsys.readouterr().err
    assert main(["select-poses", robot, "--tool", "tool", "--choose", "12", "--candidates", "300",
                 "-o", str(tmp_path / "poses.csv")]) == 0, capsys.readouterr().err
    assert main(["calibrate", robot, str(tmp_path / "data.csv"), "--tool", "tool", "--noise-mm", "0.01",
                 "--report", str(tmp_path / "r.json")]) == 0
    err = capsys.readouterr().err
    assert "degrees" not in err, err
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["calibration"]["after"]["rms_position_m"] < 1e-6     # noise-free data: fitted exactly
