"""Forward kinematics of all rows at once (kinematics.Poses) against Pinocchio and plain matrix
products."""

import numpy as np
import pytest
from conftest import arm
from test_model import TWO_BRANCHES

from modcal_pin.robot.kinematics import Poses
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import exp6

MODELS = {
    "ur10": lambda: arm("ur10"),
    "kinova (continuous)": lambda: arm("kinova"),
    "tiago (prismatic, fixed joints)": lambda: arm("tiago_no_hand"),
    "tree, two frames": lambda: from_urdf_text(TWO_BRANCHES, ["tip_b", "tip_c"]),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_kinematics_equals_pinocchio(name):
    model = MODELS[name]()
    rng = np.random.default_rng(3)
    lo, hi = model.joint_limits()
    values = rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3), (50, model.n_joints))
    index = np.arange(50) % len(model.frames)
    poses = model.kinematics(values, np.asarray(model.frame_ids)[index])[0].homogeneous()
    assert np.max(np.abs(poses - model.frame_placements(values, index))) < 1e-12


def test_poses_products_match_matrix_products():
    rng = np.random.default_rng(4)
    A = np.array([exp6(x) for x in rng.normal(0, 1, (7, 6))])
    B = np.array([exp6(x) for x in rng.normal(0, 1, (7, 6))])
    M = exp6(rng.normal(0, 1, 6))
    P, Q = Poses.of(A), Poses.of(B)
    assert np.allclose(P.compose(Q).homogeneous(), A @ B, atol=1e-14)
    assert np.allclose(P.times(M).homogeneous(), A @ M, atol=1e-14)
    assert np.allclose(P.before(M).homogeneous(), M @ A, atol=1e-14)
    assert np.allclose(P.inverse().homogeneous(), np.linalg.inv(A), atol=1e-13)
    assert np.allclose(P.inverse(rigid=False).homogeneous(), np.linalg.inv(A), atol=1e-13)
    for twist in (
        np.array([0, 0, 0, 0, 0, -1.0]),
        np.array([0, 0, 0, 0.6, 0, 0.8]),
        np.array([0, 1.0, 0, 0, 0, 0]),
    ):
        amount = rng.normal(0, 1, 7)
        expected = A @ np.array([exp6(twist * a) for a in amount])
        assert np.allclose(P.moved(twist, amount).homogeneous(), expected, atol=1e-14)
