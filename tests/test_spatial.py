import numpy as np
import pinocchio as pin
import pytest

from modcal_pin.robot.spatial import (
    adjoint,
    exp6,
    first_order,
    hat3,
    hat6,
    joint_motion,
    log6,
    matrix_to_quaternion,
    project_to_se3,
    quaternion_to_matrix,
    relative,
    rotation_angle,
)
from modcal_pin.testing import assert_se3_close, se3_distance

rng = np.random.default_rng(7)


def random_transforms(n):
    return np.array([pin.SE3.Random().homogeneous for _ in range(n)])


def test_hat3_is_the_cross_product():
    w, v = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    assert np.allclose((hat3(w) @ v[..., None])[..., 0], np.cross(w, v))


def test_adjoint_matches_pinocchio_action():
    for T in random_transforms(5):
        xi = rng.normal(size=6)
        assert np.allclose(adjoint(T) @ xi, pin.SE3(T).act(pin.Motion(xi)).vector)
        assert np.allclose(adjoint(T), pin.SE3(T).action)


def test_exp_log_round_trip_and_near_pi():
    for xi in [rng.normal(size=6), np.r_[0.1, 0.2, 0.3, 0.0, 0.0, np.pi - 1e-9], np.zeros(6)]:
        assert np.allclose(exp6(log6(exp6(xi))), exp6(xi), atol=1e-12)
    assert np.allclose(log6(exp6(np.r_[1, 2, 3, 0.1, -0.2, 0.3])), [1, 2, 3, 0.1, -0.2, 0.3])


def test_relative():
    A, B = random_transforms(2)
    assert np.allclose(relative(A, B), np.linalg.inv(A) @ B)


def test_first_order_form_is_the_papers_trans_rot():
    d = np.array([0.5, 0.2, -0.4, 0.0015, 0.001, -0.0025])
    M = first_order(d)
    trans = np.eye(4)
    trans[:3, 3] = d[:3]
    rot = np.eye(4)
    rot[:3, :3] = [[1, -d[5], d[4]], [d[5], 1, -d[3]], [-d[4], d[3], 1]]
    assert np.allclose(M, trans @ rot)
    assert np.allclose(hat6(d)[:3, :3], -hat6(d)[:3, :3].T)


def test_project_to_se3_fixes_first_order_matrices():
    M = first_order(np.r_[0, 0, 0, 0.01, 0.02, 0.03])
    P = project_to_se3(M)
    assert np.allclose(P[:3, :3] @ P[:3, :3].T, np.eye(3), atol=1e-14)
    assert np.linalg.det(P[:3, :3]) == pytest.approx(1.0)


def test_joint_motion_is_exp_of_the_twist():
    for twist in (np.r_[0, 0, 0, 0, 0.6, 0.8], np.r_[0, 0, -1.0, 0, 0, 0]):
        t = rng.uniform(-3, 3, 4)
        expected = np.array([exp6(twist * a) for a in t])
        assert np.allclose(joint_motion(twist, t), expected, atol=1e-14)


def test_rotation_angle_and_quaternions():
    for T in random_transforms(10):
        R = T[:3, :3]
        assert rotation_angle(R) == pytest.approx(np.linalg.norm(pin.log3(R)))
        q = matrix_to_quaternion(R)
        assert q[3] >= 0
        assert np.allclose(quaternion_to_matrix(q), R, atol=1e-14)
    assert rotation_angle(exp6(np.r_[0, 0, 0, 0, 0, np.pi])[:3, :3]) == pytest.approx(np.pi)


def test_assert_se3_close_uses_separate_tolerances():
    A = np.eye(4)
    B = exp6(np.r_[2e-6, 0, 0, 0, 0, 5e-7])
    dist, angle = se3_distance(A, B)
    assert dist == pytest.approx(2e-6) and angle == pytest.approx(5e-7)
    assert_se3_close(A, B, atol_m=3e-6, atol_rad=1e-6)
    with pytest.raises(AssertionError, match="m"):
        assert_se3_close(A, B, atol_m=1e-6, atol_rad=1e-6)
    with pytest.raises(AssertionError):
        assert_se3_close(A, B, atol_m=1e-5, atol_rad=1e-7)
