"""Exact contacts of a true robot: every configuration is checked here with the model's forward
kinematics (``frame_placements``), independently of the inverse kinematics that found it."""

import json

import numpy as np
import pinocchio as pin
import pytest

from modcal_pin.cli import main
from modcal_pin.exceptions import ModcalError
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.contact_campaign import Campaign, contact_campaign
from modcal_pin.planning.contact_ik import linearised
from modcal_pin.planning.contact_simulation import (
    Plane,
    distance_pairs,
    plane_contacts,
    plane_contacts_near,
    point_contacts,
    random_plane,
    random_point,
)
from modcal_pin.robot.loading import load_model

TOLERANCE = 1e-9  # m and rad

ROBOTS = {"ur10": "tool0", "panda": "panda_hand_tcp"}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    return load_model(request.param, [ROBOTS[request.param]])


def tool_points(model, values, marker=(0.0, 0.0, 0.0)):
    poses = model.frame_placements(values)
    return poses[:, :3, :3] @ np.asarray(marker) + poses[:, :3, 3]


def assert_within_limits(model, values):
    lo, hi = model.joint_limits()
    assert values.shape[1] == model.n_joints
    assert np.all(values >= lo) and np.all(values <= hi)


def angle(a, b):
    """Angles [rad] between unit vectors a (..., 3) and b (3,), accurate near zero."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), a @ b)


def test_plane_is_normalised_and_read_only():
    plane = Plane.through([1.0, 2.0, 3.0], [0.0, 0.0, 2.0])
    assert np.allclose(plane.normal, [0, 0, 1]) and plane.offset == pytest.approx(3.0)
    assert plane.signed_distance([[0.0, 0.0, 4.0]]) == pytest.approx([1.0])
    with pytest.raises(ValueError):
        plane.normal[0] = 1.0
    for normal in ([0, 0, 0], [1, 0], [np.nan, 0, 1]):
        with pytest.raises(ModcalError, match="normal"):
            Plane(np.array(normal, dtype=float), 0.0)


def test_plane_contacts_lie_on_the_plane_and_spread(robot):
    rng = np.random.default_rng(3)
    plane = random_plane(robot, rng)
    marker = np.array([0.0, 0.02, 0.1])
    values = plane_contacts(robot, plane, 20, rng, marker=marker)
    assert values.shape == (20, robot.n_joints)
    assert_within_limits(robot, values)
    points = tool_points(robot, values, marker)
    assert np.abs(points @ plane.normal - plane.offset).max() < TOLERANCE
    in_plane = points - np.outer(points @ plane.normal, plane.normal)
    assert np.linalg.norm(in_plane - in_plane.mean(axis=0), axis=1).max() > 0.05
    approach = robot.frame_placements(values)[:, :3, 2]
    assert angle(approach, approach[0]).max() > np.radians(20)


@pytest.mark.parametrize("axis", ["-z", "x"])
def test_flush_contacts_put_the_named_axis_along_the_normal(robot, axis):
    rng = np.random.default_rng(5)
    plane = random_plane(robot, rng)
    values = plane_contacts(robot, plane, 10, rng, axis=axis)
    assert_within_limits(robot, values)
    poses = robot.frame_placements(values)
    assert np.abs(plane.signed_distance(poses[:, :3, 3])).max() < TOLERANCE
    column, sign = "xyz".index(axis[-1]), -1.0 if axis.startswith("-") else 1.0
    tool_axis = poses[:, :3, column]
    assert angle(sign * tool_axis, plane.normal).max() < TOLERANCE
    assert np.allclose(tool_axis @ plane.normal, sign)  # "-z": the tool's z is -normal
    other = poses[:, :3, (column + 1) % 3]  # free to turn about the normal: they differ
    assert angle(other, other[0]).max() > np.radians(10)


def test_point_contacts_reach_the_point_from_distinct_orientations(robot):
    rng = np.random.default_rng(7)
    point = random_point(robot, rng)
    values = point_contacts(robot, point, 8, rng)
    assert values.shape == (8, robot.n_joints)
    assert_within_limits(robot, values)
    assert np.abs(tool_points(robot, values) - point).max() < TOLERANCE
    approach = robot.frame_placements(values)[:, :3, 2]
    separation = np.arccos(np.clip(approach @ approach.T, -1, 1)) + np.eye(8) * np.pi
    assert separation.min() >= np.radians(10)


def test_distance_pairs_are_exactly_the_length_apart(robot):
    rng = np.random.default_rng(11)
    marker = np.array([0.0, 0.0, 0.05])
    values = distance_pairs(robot, 6, 0.3, rng, marker=marker)
    assert values.shape == (12, robot.n_joints)
    assert_within_limits(robot, values)
    points = tool_points(robot, values, marker)
    lengths = np.linalg.norm(points[0::2] - points[1::2], axis=1)
    assert np.abs(lengths - 0.3).max() < TOLERANCE
    assert np.linalg.norm(points[0::2] - points[0], axis=1).max() > 0.05  # pairs move about


def test_unreachable_targets_are_clear_errors():
    model = load_model("ur10", ["tool0"])
    rng = np.random.default_rng(0)
    with pytest.raises(ModcalError, match=r"d = 10 m is out of reach.* 0 of 4 contacts"):
        plane_contacts(model, Plane(np.array([0.0, 0.0, 1.0]), 10.0), 4, rng)
    with pytest.raises(ModcalError, match=r"point \[10.0, 0.0, 0.0\] m is out of reach"):
        point_contacts(model, [10.0, 0.0, 0.0], 4, rng)
    with pytest.raises(ModcalError, match="distance of 5 m is out of reach"):
        distance_pairs(model, 2, 5.0, rng)


def test_bad_requests_name_the_value():
    model = load_model("ur10", ["tool0"])
    rng = np.random.default_rng(0)
    plane = Plane(np.array([0.0, 0.0, 1.0]), 0.5)
    with pytest.raises(ModcalError, match=r"tool axis 'w'.*x, -x, y, -y, z, -z"):
        plane_contacts(model, plane, 3, rng, axis="w")
    with pytest.raises(ModcalError, match="number of contacts 0"):
        plane_contacts(model, plane, 0, rng)
    with pytest.raises(ModcalError, match="marker"):
        plane_contacts(model, plane, 3, rng, marker=[0.0, 0.1])
    with pytest.raises(ModcalError, match="number of contacts 2.*>= 3"):
        point_contacts(model, [0.5, 0.0, 0.5], 2, rng)
    with pytest.raises(ModcalError, match="distance -0.1 m"):
        distance_pairs(model, 2, -0.1, rng)


def test_contacts_of_a_chain_seen_from_a_base_frame():
    """TALOS standing on its left sole flat on a table with its left hand: the plane is in the
    sole's frame, checked against the root-frame poses of both frames."""
    hand, sole = "gripper_left_base_link", "left_sole_link"
    model = load_model("talos", [hand]).seen_from(sole)
    assert model.n_joints == 15
    rng = np.random.default_rng(2)
    table = Plane(np.array([0.0, 0.0, 1.0]), 0.8)
    values = plane_contacts(model, table, 6, rng, axis="-z")
    assert_within_limits(model, values)
    both = load_model("talos", [hand, sole])  # the root frame's view of the same joints
    assert set(both.joints) == set(model.joints)
    columns = [model.joints.index(j) for j in both.joints]
    root_hand, root_sole = (both.frame_placements(values[:, columns], k) for k in (0, 1))
    sole_hand = np.linalg.inv(root_sole) @ root_hand
    assert np.abs(table.signed_distance(sole_hand[:, :3, 3])).max() < TOLERANCE
    assert angle(-sole_hand[:, :3, 2], table.normal).max() < TOLERANCE


def test_contacts_near_given_starts_stay_near_them():
    model = load_model("panda", ["panda_hand_tcp"])
    rng = np.random.default_rng(13)
    plane = random_plane(model, rng)
    contacts = plane_contacts(model, plane, 5, rng, axis="-z")
    starts = contacts + rng.normal(0.0, 0.02, contacts.shape)
    values, found = plane_contacts_near(model, plane, starts, axis="-z")
    assert found.all()
    poses = model.frame_placements(values)
    assert np.abs(plane.signed_distance(poses[:, :3, 3])).max() < TOLERANCE
    assert angle(-poses[:, :3, 2], plane.normal).max() < TOLERANCE
    assert np.abs(values - starts).max() < 0.2
    far = Plane(np.array([0.0, 0.0, 1.0]), 10.0)
    assert not plane_contacts_near(model, far, starts)[1].any()


def test_difference_jacobian_is_pinocchios():
    """The inverse kinematics' Jacobian (central differences of frame_placements) of the tool
    point equals Pinocchio's frame Jacobian in LOCAL_WORLD_ALIGNED (the UR10 from its root)."""
    model = load_model("ur10", ["tool0"])
    values = random_configurations(model, 3, np.random.default_rng(4))
    _, jacobian = linearised(model, lambda poses, rows: poses[..., :3, 3], values, np.arange(3))
    pinocchio_model = model.pinocchio_model()
    data = pinocchio_model.createData()
    for q, numeric in zip(model.configurations(values), jacobian):
        pin.computeJointJacobians(pinocchio_model, data, q)
        pin.updateFramePlacements(pinocchio_model, data)
        analytic = pin.getFrameJacobian(
            pinocchio_model, data, model.frame_ids[0], pin.LOCAL_WORLD_ALIGNED
        )[:3]
        assert np.abs(numeric - analytic[:, list(range(model.n_joints))]).max() < 1e-8


def test_a_point_reached_in_too_few_orientations_is_an_error():
    """The UR10 with its pan and wrist locked is a planar two-link arm: it reaches a point in at
    most two ways (elbow up and down), too few for a fixed point."""
    locked = {"shoulder_pan_joint": [0.0], "wrist_1_joint": [0.3], "wrist_2_joint": [0.5]}
    model = load_model("ur10", ["tool0"], lock={**locked, "wrist_3_joint": [0.0]})
    point = model.frame_placements([[0.4, 1.0]])[0, :3, 3]
    with pytest.raises(ModcalError, match="from 2 orientations .* at least 3"):
        point_contacts(model, point, 3, np.random.default_rng(0))


def test_a_campaign_of_both_hands_touches_a_plane_each(tmp_path):
    """TALOS on its left sole touching with each hand (a shared torso): each hand's rows name it,
    touch its own plane exactly (the full model's kinematics of that frame), and keep the other
    arm's joints within their limits; score-poses scores them and calibrate fits both planes in
    one problem."""
    hands = ("gripper_left_base_link", "gripper_right_base_link")
    model = load_model("talos", list(hands)).seen_from("left_sole_link")
    contacts, targets = contact_campaign(model, Campaign("flush", 1, 4), np.random.default_rng(0))
    assert contacts.targets == ("P1",) * 4 + ("P2",) * 4
    assert contacts.frames == (hands[0],) * 4 + (hands[1],) * 4
    values = np.array(contacts.joint_values)
    assert_within_limits(model, values)
    for k, hand in enumerate(hands):
        rows = np.flatnonzero(np.array(contacts.frames) == hand)
        plane = targets["planes"][f"P{k + 1}"]
        poses = model.frame_placements(values[rows], hand)
        normal = np.array(plane["normal"])
        assert np.abs(poses[:, :3, 3] @ normal - plane["offset_m"]).max() < TOLERANCE
        assert angle(-poses[:, :3, 2], normal).max() < TOLERANCE
    touches, report = tmp_path / "touches.csv", tmp_path / "report.json"
    args = ["--tool", ",".join(hands), "--base", "left_sole_link"]
    assert main(["simulate", "talos", *args, "--contacts", "flush", "--targets", "1",
                 "--poses", "8", "-o", str(touches)]) == 0  # fmt: skip
    assert "frame" in touches.read_text().splitlines()[0].split(",")
    assert main(["score-poses", "talos", str(touches), *args]) == 0
    assert main(["calibrate", "talos", str(touches), *args, "--report", str(report)]) == 0
    assert set(json.loads(report.read_text())["registration"]["planes"]) == {"P1", "P2"}
