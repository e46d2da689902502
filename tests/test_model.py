import numpy as np
import pinocchio as pin
import pytest
from conftest import arm

from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.robot.loading import (
    example_robot_data_urdf,
    from_pinocchio,
    from_urdf_file,
    from_urdf_text,
    load_model,
)
from modcal_pin.robot.packages import resolve_uri

TWO_BRANCHES = """<robot name="tree">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
  <link name="tip_b"/><link name="tip_c"/>
  <joint name="ja" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="jb" type="prismatic"><parent link="a"/><child link="b"/>\
<origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>
  <joint name="jc" type="continuous"><parent link="a"/><child link="c"/><origin xyz="-0.2 0 0"/>
    <axis xyz="0 0.6 0.8"/></joint>
  <joint name="tb" type="fixed"><parent link="b"/><child link="tip_b"/>
    <origin xyz="0 0 0.05"/></joint>
  <joint name="tc" type="fixed"><parent link="c"/><child link="tip_c"/>
    <origin xyz="0.05 0 0"/></joint>
</robot>"""


def test_load_from_file_text_name_and_pin_model(tmp_path):
    path, _ = example_robot_data_urdf("ur10")
    by_name = load_model("ur10", ["tool0"])
    by_file = load_model(str(path), ["tool0"])
    by_text = load_model(path.read_text(), "tool0")
    by_pin = load_model(by_name.pinocchio_model(), ["tool0"])
    q = np.random.default_rng(0).uniform(-3, 3, (5, 6))
    for other in (by_file, by_text, by_pin):
        assert other.joints == by_name.joints
        assert np.allclose(other.frame_placements(q), by_name.frame_placements(q), atol=1e-15)
    assert by_name.source_urdf == path.read_text() and by_pin.source_urdf is None
    assert by_name.joints == (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    )


def test_only_chain_joints_are_required():
    panda = arm("panda")
    assert len(panda.joints) == 7 and all("finger" not in j for j in panda.joints)
    tiago = arm("tiago_no_hand")
    assert tiago.joints[0] == "torso_lift_joint" and tiago.joint_kinds[0] == "prismatic"
    assert not any(j.startswith(("head", "wheel")) for j in tiago.joints)


def test_tree_with_prismatic_and_continuous_joints():
    model = from_urdf_text(TWO_BRANCHES, ["tip_b", "tip_c"])
    assert model.joints == ("ja", "jb", "jc")
    assert model.joint_kinds == ("revolute", "prismatic", "continuous")
    assert np.allclose(model.joint_twists[2], [0, 0, 0, 0, 0.6, 0.8])
    Q = model.configurations([[0.3, 0.1, 2.5]])
    assert Q.shape == (1, 4) and np.allclose(Q[0, 2:], [np.cos(2.5), np.sin(2.5)])
    lo, hi = model.joint_limits()
    assert np.allclose(lo, [-2, 0, -np.pi]) and np.allclose(hi, [2, 0.3, np.pi])
    T = model.frame_placements([[0.0, 0.1, 0.0]], "tip_b")[0]
    assert np.allclose(T[:3, 3], [0.2 + 0.15, 0, 0.1])


def test_continuous_joints_of_kinova():
    kinova = arm("kinova")
    assert kinova.joint_kinds.count("continuous") == 3
    pm = kinova.pinocchio_model()
    assert pm.nq == 9 and pm.nv == 6
    q = np.array([[0.1, 2.0, 1.5, -2.9, 1.0, 3.0]])
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, kinova.configurations(q)[0])
    assert np.allclose(kinova.frame_placements(q)[0], data.oMf[kinova.frame_ids[0]].homogeneous)


def test_never_mutates_the_given_model():
    base = arm("ur10")
    pm = base.pinocchio_model()
    before = pm.jointPlacements[2].homogeneous.copy()
    model = from_pinocchio(pm, ["tool0"])
    pm.jointPlacements[2] = pin.SE3.Identity()
    assert np.allclose(model.pinocchio_model().jointPlacements[2].homogeneous, before)
    assert model.joint_twists.flags.writeable is False


def test_bad_frames_and_sources(tmp_path):
    with pytest.raises(UnknownNameError, match="unknown frame 'tool9'.*tool0"):
        load_model("ur10", ["tool9"])
    with pytest.raises(InvalidValueError, match="no measured frame"):
        load_model("ur10", [])
    with pytest.raises(InvalidValueError, match="repeat"):
        load_model("ur10", ["tool0", "tool0"])
    with pytest.raises(UnknownNameError, match="unknown example-robot-data robot 'ur99'.*ur10"):
        load_model("ur99", ["tool0"])
    with pytest.raises(ModcalError, match="does not exist"):
        load_model(str(tmp_path / "missing.urdf"), ["tool0"])
    with pytest.raises(InvalidValueError, match="joint .j. has no <parent link"):
        load_model(
            "<robot name='x'><link name='a'/><joint name='j' type='revolute'></joint></robot>",
            ["a"],
        )
    with pytest.raises(InvalidValueError, match=r"shape \(1, 2\).*\(N, 6\)"):
        arm("ur10").configurations([[0.0, 1.0]])
    with pytest.raises(InvalidValueError, match="NaN"):
        arm("ur10").configurations([[0.0, 1.0, np.nan, 0, 0, 0]])


def test_unsupported_joint_on_the_chain_is_named():
    text = """<robot name="r"><link name="a"/><link name="b"/>
      <joint name="float" type="floating"><parent link="a"/><child link="b"/></joint></robot>"""
    with pytest.raises(ModcalError, match="joint 'float'.*revolute, continuous and prismatic"):
        from_urdf_text(text, ["b"])


def test_package_uris_resolve(tmp_path):
    mesh = tmp_path / "share" / "my_robot" / "meshes" / "link.stl"
    mesh.parent.mkdir(parents=True)
    mesh.write_text("solid")
    dirs = (str(tmp_path / "share"),)
    assert resolve_uri("package://my_robot/meshes/link.stl", dirs) == str(mesh)
    assert resolve_uri(
        "package://my_robot/meshes/link.stl", (str(tmp_path / "share" / "my_robot"),)
    ) == str(mesh)
    assert resolve_uri("package://other/x.stl", dirs) is None
    assert resolve_uri("meshes/link.stl", (), base_dir=str(tmp_path / "share" / "my_robot")) == str(
        mesh
    )
    urdf = tmp_path / "share" / "my_robot" / "urdf" / "r.urdf"
    urdf.parent.mkdir()
    urdf.write_text(TWO_BRANCHES)
    model = from_urdf_file(urdf, ["tip_b"])
    assert resolve_uri("package://my_robot/meshes/link.stl", model.package_dirs) == str(mesh)
    ur10 = arm("ur10")
    assert (
        resolve_uri(
            "package://example-robot-data/robots/ur_description/meshes/ur10/visual/base.dae",
            ur10.package_dirs,
        )
        is not None
    )
