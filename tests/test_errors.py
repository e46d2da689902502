import numpy as np
import pytest
from conftest import arm

from modcal_pin.engine.error_geometry import ErrorGeometry, ErrorParameters, apply_errors
from modcal_pin.engine.error_model import error_layout, registration_blocks, tool_carrier
from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.robot.spatial import exp6, first_order
from modcal_pin.testing import assert_se3_close

rng = np.random.default_rng(3)


def test_layout_blocks_and_names():
    ur10 = arm("ur10")
    six = error_layout(ur10)
    assert [b.kind for b in six.blocks] == ["joint"] * 6 + ["fixed"]
    assert six.blocks[-1].name == "wrist_3_link-tool0_fixed_joint"
    assert six.size == 42 and six.names[:7] == (
        "shoulder_pan_joint.dx",
        "shoulder_pan_joint.dy",
        "shoulder_pan_joint.dz",
        "shoulder_pan_joint.rx",
        "shoulder_pan_joint.ry",
        "shoulder_pan_joint.rz",
        "shoulder_lift_joint.dx",
    )
    seven = error_layout(ur10, offsets=True)
    assert seven.size == 6 * 7 + 6 and seven.names[6] == "shoulder_pan_joint.dq"
    assert seven.blocks[-1].kind == "fixed" and not seven.is_registration.any()
    full = registration_blocks(seven, ["tool0"], translation_only=True)
    assert [b.kind for b in full.blocks[-2:]] == ["base", "marker"]
    assert full.size == seven.size + 6 + 3 and full.names[-3:] == (
        "marker:tool0.dx",
        "marker:tool0.dy",
        "marker:tool0.dz",
    )
    assert (
        full.is_registration.sum() == 9
        and full.is_length[-3:].all()
        and full.names[: seven.size] == seven.names
    )
    with pytest.raises(InvalidValueError, match="already has registration"):
        registration_blocks(full)
    assert error_layout(ur10, tool=False).size == 36
    tiago = error_layout(arm("tiago_no_hand"), offsets=True)
    assert tiago.blocks[0].prismatic and tiago.is_length[6] and not tiago.is_length[13]


def test_tool_block_needs_a_fixed_joint():
    model = arm("ur10", ["wrist_3_link", "tool0"])
    with pytest.raises(ModcalError, match="wrist_3_link.*no fixed joint.*without a tool block"):
        error_layout(model, tool=True)
    assert error_layout(model, tool=False).size == 36
    auto = error_layout(model)  # "auto": a tool block where there is a mount
    assert [b.name for b in auto.blocks if b.kind == "fixed"] == ["wrist_3_link-tool0_fixed_joint"]
    assert tool_carrier(model, "wrist_3_link") is None
    assert tool_carrier(model, "tool0") == "wrist_3_link-tool0_fixed_joint"
    with pytest.raises(InvalidValueError, match="tool = 'yes'"):
        error_layout(model, tool="yes")


def test_a_name_shared_by_a_link_and_a_joint_means_the_link():
    text = """<robot name="r"><link name="base"/><link name="gripper"/>
      <joint name="gripper" type="revolute"><parent link="base"/><child link="gripper"/>
        <origin xyz="0 0 0.1"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    from modcal_pin.robot.loading import from_urdf_text

    model = from_urdf_text(text, ["gripper"])
    assert model.structure.frame_kinds[model.frame_ids[0]] == "body"
    assert error_layout(model).size == 6
    with pytest.raises(UnknownNameError, match="not a fixed joint"):
        error_layout(arm("ur10"), fixed_joints=["elbow_joint"])


def test_zero_errors_give_the_same_model_bit_for_bit():
    model = arm("panda")
    layout = error_layout(model, offsets=True)
    same = apply_errors(model, ErrorParameters.zeros(layout))
    a, b = model.pinocchio_model(), same.pinocchio_model()
    assert all(
        np.array_equal(a.jointPlacements[j].homogeneous, b.jointPlacements[j].homogeneous)
        for j in range(a.njoints)
    )
    assert all(
        np.array_equal(fa.placement.homogeneous, fb.placement.homogeneous)
        for fa, fb in zip(a.frames, b.frames)
    )


def test_joint_block_right_multiplies_the_joint_placement():
    model = arm("tiago_no_hand")  # fixed joints precede some movable joints
    layout = error_layout(model, offsets=True)
    x = ErrorParameters(layout, rng.normal(0, 1e-2, layout.size))
    perturbed = apply_errors(model, x)
    before, after = model.pinocchio_model(), perturbed.pinocchio_model()
    for k, (j, S) in enumerate(zip(model.joint_ids, model.joint_twists)):
        xi = x.block(k)
        expected = before.jointPlacements[j].homogeneous @ exp6(xi[:6]) @ exp6(S * xi[6])
        assert np.allclose(after.jointPlacements[j].homogeneous, expected, atol=1e-15)
    assert (
        model.pinocchio_model().jointPlacements[1] == before.jointPlacements[1]
    )  # nominal untouched


def test_fixed_block_moves_everything_behind_the_fixed_joint():
    model = arm("panda", ["panda_hand_tcp"])
    layout = error_layout(model, tool=False, fixed_joints=["panda_hand_joint"])
    xi = rng.normal(0, 1e-2, 6)
    values = np.zeros(layout.size)
    values[-6:] = xi
    perturbed = apply_errors(model, ErrorParameters(layout, values))
    a, b = model.pinocchio_model(), perturbed.pinocchio_model()
    hand_joint = a.frames[a.getFrameId("panda_hand_joint")].placement.homogeneous
    conj = hand_joint @ exp6(xi) @ np.linalg.inv(hand_joint)
    for name in ("panda_hand", "panda_hand_tcp_joint", "panda_hand_tcp"):
        f = a.getFrameId(name)
        assert np.allclose(
            b.frames[f].placement.homogeneous, conj @ a.frames[f].placement.homogeneous, atol=1e-15
        )
    finger = a.getJointId("panda_finger_joint1")
    assert np.allclose(
        b.jointPlacements[finger].homogeneous,
        conj @ a.jointPlacements[finger].homogeneous,
        atol=1e-15,
    )
    f8 = a.getFrameId("panda_link8")
    assert np.array_equal(b.frames[f8].placement.homogeneous, a.frames[f8].placement.homogeneous)


def test_registration_blocks_never_change_the_robot():
    model = arm("ur10")
    layout = registration_blocks(error_layout(model, tool=False), model.frames)
    values = np.zeros(layout.size)
    values[layout.is_registration] = rng.normal(0, 1e-1, layout.is_registration.sum())
    moved = apply_errors(model, ErrorParameters(layout, values))
    q = rng.uniform(-3, 3, (4, 6))
    assert np.array_equal(moved.frame_placements(q), model.frame_placements(q))
    assert ErrorGeometry(model, layout).edited_joints() == model.joints


def test_first_order_mode_is_the_papers_product():
    model = arm("ur10")
    layout = error_layout(model, tool=False)
    x = ErrorParameters(layout, rng.normal(0, 1e-3, layout.size))
    fo = apply_errors(model, x, mode="first_order")
    assert not fo.rigid
    q = rng.uniform(-3, 3, (3, 6))
    pm = model.pinocchio_model()
    for n in range(3):
        T = np.eye(4)
        for k, j in enumerate(model.joint_ids):
            T = (
                T
                @ pm.jointPlacements[j].homogeneous
                @ first_order(x.block(k))
                @ exp6(model.joint_twists[k] * q[n, k])
            )
        T = T @ pm.frames[model.frame_ids[0]].placement.homogeneous
        assert np.allclose(fo.frame_placements(q[n : n + 1])[0], T, atol=1e-14)
    rigid = apply_errors(model, x)
    assert_se3_close(fo.frame_placements(q), rigid.frame_placements(q), atol_m=1e-4, atol_rad=1e-4)


def test_parameters_round_trip_through_transforms():
    model = arm("kinova")
    layout = registration_blocks(
        error_layout(model, offsets=True), model.frames, translation_only=True
    )
    x = ErrorParameters(layout, rng.normal(0, 1e-2, layout.size))
    geometry = ErrorGeometry(model, layout)
    back = geometry.parameters(geometry.transforms(x), geometry.offsets(x))
    assert np.allclose(back.values, x.values, atol=1e-15)


def test_error_parameters_validate():
    layout = error_layout(arm("ur10"))
    with pytest.raises(InvalidValueError, match="41 error values.*42"):
        ErrorParameters(layout, np.zeros(41))
    with pytest.raises(InvalidValueError, match="NaN"):
        ErrorParameters(layout, np.full(42, np.nan))
    with pytest.raises(UnknownNameError, match="unknown error parameter 'elbow.dx'"):
        ErrorParameters.from_dict(layout, {"elbow.dx": 1.0})
    x = ErrorParameters.from_dict(layout, {"elbow_joint.rz": 0.5})
    assert x.as_dict()["elbow_joint.rz"] == 0.5
    with pytest.raises(ValueError):
        x.values[0] = 1.0
    with pytest.raises(InvalidValueError, match="error mode 'exact'"):
        ErrorGeometry(arm("ur10"), layout).transforms(x, mode="exact")
