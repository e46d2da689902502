"""The calibrated URDF's rpy: of all exact triples of each calibrated rotation, the one nearest the
nominal's in the file, at gimbal lock and across yaw = pi too; the overlay writes the same."""

import itertools
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from conftest import arm

from modcal_pin.engine.error_geometry import ErrorParameters, apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.output.export import RPY_FAR_RAD, calibrated_origins, export_urdf, origin_rpy
from modcal_pin.output.overlay import overlay_yaml
from modcal_pin.robot.loading import from_urdf_text, load_model
from modcal_pin.robot.spatial import quaternion_to_matrix, rpy_to_matrix
from modcal_pin.testing import assert_se3_close

TIAGO_URDF = Path(__file__).parent.parent / "examples" / "data" / "tiago" / "tiago_48_schunk.urdf"
# arm_4_joint's correction (dx, dy, dz, rx, ry, rz) [m, rad] in a fit of the real TIAGo recording
# (examples/data/tiago, 2021-11-30, marker 1, noise 1 mm): a 3.5 mrad rotation at gimbal lock
TIAGO_ARM_4 = {
    "dx": -0.00130683,
    "dy": 0.00271914,
    "dz": 0.00379417,
    "rx": -0.00318546,
    "ry": -0.00128444,
    "rz": -0.00057646,
}


def all_exact_triples(R):
    """Every exact rpy triple of R from both branches, each angle shifted by -2, ..., 2 whole turns
    (an enumeration independent of the exporter's)."""
    r, p, y = pin.rpy.matrixToRpy(R)
    out = []
    for base in (np.array([r, p, y]), np.array([r + np.pi, np.pi - p, y + np.pi])):
        for turns in itertools.product(range(-2, 3), repeat=3):
            candidate = base + 2 * np.pi * np.array(turns)
            if (
                np.max(np.abs(rpy_to_matrix(candidate) - R)) < 1e-9
            ):  # matrixToRpy loses digits near gimbal lock
                out.append(candidate)
    return out


def written_rpy(text: str, joint: str) -> np.ndarray:
    """The rpy attribute of ``joint``'s <origin> in URDF text."""
    element = re.search(rf'<joint name="{joint}".*?</joint>', text, re.S).group()
    return np.array([float(v) for v in re.search(r'rpy="([^"]*)"', element).group(1).split()])


def check_nearest(text, model, calibrated, layout, joint, nominal_rpy):
    """The URDF's rpy for ``joint`` reproduces the calibrated rotation to 1e-12 and is no farther
    from ``nominal_rpy`` than any other exact triple; returns it."""
    R = calibrated_origins(model, calibrated, layout)[joint][:3, :3]
    rpy = written_rpy(text, joint)
    assert np.max(np.abs(rpy_to_matrix(rpy) - R)) < 1e-12
    best = min(np.linalg.norm(c - nominal_rpy) for c in all_exact_triples(R))
    assert np.linalg.norm(rpy - nominal_rpy) <= best + 1e-9
    return rpy


def test_tiago_arm_4_joint_at_gimbal_lock_is_written_as_the_nearest_exact_triple():
    model = load_model(str(TIAGO_URDF), ["wrist_ft_tool_link"])
    layout = error_layout(model, tool=False)
    calibrated = apply_errors(
        model,
        ErrorParameters.from_dict(
            layout, {f"arm_4_joint.{key}": value for key, value in TIAGO_ARM_4.items()}
        ),
    )
    text = export_urdf(model, calibrated, layout)
    nominal = np.array([-1.57079632679, -1.57079632679, 0.0])  # as in the file
    rpy = check_nearest(text, model, calibrated, layout, "arm_4_joint", nominal)
    R = calibrated_origins(model, calibrated, layout)["arm_4_joint"][:3, :3]
    jump = np.linalg.norm(np.array(pin.rpy.matrixToRpy(R)) - nominal)  # what matrixToRpy writes
    assert jump > 4 and np.linalg.norm(rpy - nominal) < 0.5 * jump
    info = origin_rpy(model, calibrated, layout)["arm_4_joint"]
    assert np.array_equal(info.rpy, rpy) and np.allclose(info.nominal, nominal, atol=1e-12)
    assert (
        info.changed and info.far and info.distance_rad > RPY_FAR_RAD
    )  # gimbal lock cannot express it
    assert np.max(np.abs(quaternion_to_matrix(info.quaternion) - R)) < 1e-12
    assert not origin_rpy(model, calibrated, layout)["arm_3_joint"].changed
    reloaded = from_urdf_text(text, model.frames)
    q = np.random.default_rng(1).uniform(*model.joint_limits(), (20, model.n_joints))
    assert_se3_close(reloaded.frame_placements(q), calibrated.frame_placements(q), 1e-12, 1e-12)


@pytest.mark.parametrize("joint", ["shoulder_lift_joint", "wrist_1_joint"])
def test_ur10_gimbal_lock_joints_read_small_where_rpy_can_say_it(joint):
    model = arm("ur10")
    layout = error_layout(model, offsets=True)
    nominal = np.array([0.0, 1.57079632679, 0.0])
    for component in ("rx", "ry", "rz", "dq"):
        calibrated = apply_errors(
            model, ErrorParameters.from_dict(layout, {f"{joint}.{component}": 1e-3})
        )
        text = export_urdf(model, calibrated, layout)
        rpy = check_nearest(text, model, calibrated, layout, joint, nominal)
        info = origin_rpy(model, calibrated, layout)[joint]
        # at pitch pi/2 roll and yaw both turn about the joint frame's x axis: a turn about its
        # z has no rpy near
        assert info.far == (component == "rz"), (component, rpy)
        if component != "rz":
            assert np.max(np.abs(rpy - nominal)) < 1.01e-3, (component, rpy)
        overlay = yaml.safe_load(overlay_yaml(model, calibrated, layout))["kinematics"][joint]
        assert np.array_equal(
            [overlay["roll"], overlay["pitch"], overlay["yaw"]], rpy
        )  # the same choice


def one_joint_urdf(rpy) -> str:
    return f"""<robot name="one"><link name="base"/><link name="l1"/><link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0.1 0 0.2" rpy="{" ".join(repr(float(v)) for v in rpy)}"/><axis xyz="0 0 1"/>
    <limit effort="1" lower="-3" upper="3" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l1"/><child link="tool"/>
    <origin xyz="0.3 0 0"/></joint>
</robot>"""


@pytest.mark.parametrize("yaw, change", [(3.14159, 1e-3), (-3.14159, -1e-3), (3.14, 2e-3)])
def test_a_small_change_across_yaw_pi_stays_near_the_nominal_yaw(yaw, change):
    model = from_urdf_text(one_joint_urdf([0.0, 0.0, yaw]), ["tool"])
    layout = error_layout(model, tool=False)
    calibrated = apply_errors(model, ErrorParameters.from_dict(layout, {"j1.rz": change}))
    text = export_urdf(model, calibrated, layout)
    rpy = check_nearest(text, model, calibrated, layout, "j1", np.array([0.0, 0.0, yaw]))
    assert np.allclose(rpy, [0.0, 0.0, yaw + change], rtol=0.0, atol=1e-12)  # Rz(yaw) Rz(change)
    assert (
        abs(pin.rpy.matrixToRpy(rpy_to_matrix(rpy))[2] - (yaw + change)) > 6
    )  # Pinocchio's reading jumps


@pytest.mark.slow
def test_written_rpy_is_exact_and_never_farther_than_another_exact_triple():
    rng = np.random.default_rng(2)
    for case in range(150):
        nominal = rng.uniform(-3.2, 3.2, 3)
        if case % 3 == 0:
            nominal[1] = rng.choice(
                [np.pi / 2, -np.pi / 2, 1.5708, -1.5708]
            )  # at or near gimbal lock
        elif case % 3 == 1:
            nominal[2] = rng.choice([np.pi, -np.pi, 3.14159, -3.14159])  # yaw at pi
        model = from_urdf_text(one_joint_urdf(nominal), ["tool"])
        layout = error_layout(model, tool=False)
        scale = rng.choice([1e-4, 1e-2, 1.0])
        change = {
            f"j1.{key}": value
            for key, value in zip(("dx", "rx", "ry", "rz"), rng.normal(0, scale, 4))
        }
        calibrated = apply_errors(model, ErrorParameters.from_dict(layout, change))
        text = export_urdf(model, calibrated, layout)
        rpy = check_nearest(text, model, calibrated, layout, "j1", nominal)
        assert np.isclose(
            origin_rpy(model, calibrated, layout)["j1"].distance_rad,
            np.linalg.norm(rpy - nominal),
            rtol=0.0,
            atol=1e-9,
        )
