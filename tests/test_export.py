"""The calibrated URDF: the user's file with only the calibrated <origin>s changed, losslessly."""

import numpy as np
import pytest
from lxml import etree

from modcal_pin.error_model import ErrorParameters, apply_errors, error_layout
from modcal_pin.exceptions import ModcalError
from modcal_pin.export import export_urdf
from modcal_pin.identify import identify
from modcal_pin.model import from_pinocchio, from_urdf_text
from modcal_pin.testing import assert_se3_close

from conftest import arm, dataset, perturbed

RICH = """<?xml version="1.0"?>
<!-- a robot with everything a real URDF has -->
<robot name="rich" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <link name="base"><visual><geometry><mesh filename="package://rich_description/meshes/base.dae"/></geometry></visual></link>
  <link name="l1"/><link name="l2"/><link name="l2b"/><link name="tool"/>
  <joint type="revolute" name="j1"><parent link="base"/><child link="l1"/>
    <origin rpy="0 0 0.3" xyz="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit effort="1" lower="-3" upper="3" velocity="1"/><calibration rising="0.1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <axis xyz="0 1 0"/><limit effort="1" lower="-3" upper="3" velocity="1"/></joint>
  <joint name="j2b" type="revolute"><parent link="l1"/><child link="l2b"/><origin xyz="0 0.1 0"/>
    <axis xyz="0 1 0"/><limit effort="1" lower="-3" upper="3" velocity="1"/><mimic joint="j2" multiplier="-1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.3 0 0" rpy="0 0 0"/></joint>
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type><joint name="j1"/></transmission>
  <gazebo reference="l1"><material>Gazebo/Orange</material></gazebo>
  <my_vendor_tag answer="42">keep me</my_vendor_tag>
</robot>
"""


def differences(a: str, b: str):
    """(path, what) pairs where two XML documents differ, comparing tags, attributes in order, text and comments."""
    out = []

    def walk(x, y, path):
        if x.tag != y.tag:
            out.append((path, "tag"))
            return
        if list(x.attrib.keys()) != list(y.attrib.keys()):
            out.append((path, "attribute order"))
        for key in x.attrib:
            if x.attrib.get(key) != y.attrib.get(key):
                out.append((f"{path}@{key}", "value"))
        if (x.text or "") != (y.text or "") or (x.tail or "") != (y.tail or ""):
            out.append((path, "text"))
        if len(x) != len(y):
            out.append((path, "children"))
            return
        for k, (cx, cy) in enumerate(zip(x, y)):
            name = cx.get("name") if isinstance(cx.tag, str) else "comment"
            walk(cx, cy, f"{path}/{cx.tag if isinstance(cx.tag, str) else 'comment'}[{name or k}]")

    parser = etree.XMLParser(remove_comments=False)
    walk(etree.fromstring(a.encode(), parser), etree.fromstring(b.encode(), parser), "robot")
    return out


def test_rich_urdf_survives_and_only_calibrated_origins_change():
    model = from_urdf_text(RICH, ["tool"])
    layout = error_layout(model, offsets=True)
    x = ErrorParameters(layout, np.random.default_rng(0).normal(0, 1e-3, layout.size))
    calibrated = apply_errors(model, x)
    text = export_urdf(model, calibrated, layout)
    changed = {path for path, _ in differences(RICH, text)}
    for path in changed:
        assert path.endswith(("@xyz", "@rpy")) or path.endswith("joint[j2]"), path
    assert any("joint[j2]" in p for p in changed)              # <origin> inserted where there was none
    assert any("joint[tool_joint]" in p for p in changed)      # the tool block
    assert not any("j2b" in p for p in changed)
    for kept in ("<!-- a robot with everything", "package://rich_description/meshes/base.dae", "<transmission",
                 "<gazebo", '<mimic joint="j2"', 'my_vendor_tag answer="42">keep me<', '<calibration rising="0.1"/>',
                 'type="revolute" name="j1"'):
        assert kept in text
    assert text.startswith("<?xml")
    reloaded = from_urdf_text(text, ["tool"])
    q = np.random.default_rng(1).uniform(-3, 3, (20, 2))
    assert_se3_close(reloaded.frame_placements(q), calibrated.frame_placements(q), 1e-12, 1e-12)


@pytest.mark.parametrize("name", ["ur10", "panda", "tiago_no_hand", "kinova"])
def test_zero_errors_export_gives_the_same_robot(name):
    model = arm(name)
    layout = error_layout(model, offsets=True)
    text = export_urdf(model, apply_errors(model, ErrorParameters.zeros(layout)), layout)
    reloaded = from_urdf_text(text, model.frames)
    lo, hi = model.joint_limits()
    q = np.random.default_rng(2).uniform(np.maximum(lo, -3), np.minimum(hi, 3), (30, model.n_joints))
    assert_se3_close(reloaded.frame_placements(q), model.frame_placements(q), 1e-12, 1e-12)


def scara():
    from modcal_pin.assembly.aim_files import load_assembly
    from modcal_pin.assembly.compiler import compile_assembly
    from modcal_pin.cli.demo import PAPER_SCARA

    compiled = compile_assembly(load_assembly(PAPER_SCARA))
    return from_urdf_text(compiled.urdf, compiled.leaf_frames)


ROBOTS = {"ur10": lambda: arm("ur10"), "panda": lambda: arm("panda"), "scara (AIM)": scara}


@pytest.mark.parametrize("name", list(ROBOTS))
def test_calibrating_the_nominal_robot_exports_the_same_robot(name):
    model = ROBOTS[name]()
    layout = error_layout(model, offsets=True)
    result = identify(model, dataset(model, 40, seed=1), layout, known_base=True, known_marker=True)
    assert np.max(np.abs(result.parameters.values)) < 1e-12
    reloaded = from_urdf_text(export_urdf(model, result.calibrated, layout), model.frames)
    lo, hi = model.joint_limits()
    q = np.random.default_rng(2).uniform(np.maximum(lo, -3), np.minimum(hi, 3), (50, model.n_joints))
    assert_se3_close(reloaded.frame_placements(q), model.frame_placements(q), 1e-12, 1e-12)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_identified_model_round_trips_through_urdf(name):
    model = ROBOTS[name]()
    truth, _ = perturbed(model, seed=3)
    layout = error_layout(model, offsets=True)
    result = identify(model, dataset(truth, 50, seed=4), layout, known_base=True, known_marker=True)
    reloaded = from_urdf_text(export_urdf(model, result.calibrated, layout), model.frames)
    lo, hi = model.joint_limits()
    q = np.random.default_rng(5).uniform(np.maximum(lo, -3), np.minimum(hi, 3), (100, model.n_joints))
    assert_se3_close(reloaded.frame_placements(q), result.calibrated.frame_placements(q), 1e-9, 1e-9)
    assert_se3_close(reloaded.frame_placements(q), truth.frame_placements(q), 1e-9, 1e-9)


def root_child_joints(urdf: str) -> set[str]:
    robot = etree.fromstring(urdf.encode())
    joints = robot.findall("joint")
    children = {j.find("child").get("link") for j in joints}
    roots = [l.get("name") for l in robot.findall("link") if l.get("name") not in children]
    return {j.get("name") for j in joints if j.find("parent").get("link") in roots}


@pytest.mark.parametrize("name", ["ur10", "tiago"])
def test_real_urdfs_change_only_in_calibrated_origins(name):
    frame = {"ur10": "tool0", "tiago": "arm_tool_link"}[name]
    model = arm(name, [frame])
    layout = error_layout(model, offsets=True)
    calibrated = apply_errors(model, ErrorParameters(layout, np.random.default_rng(6).normal(0, 1e-3, layout.size)))
    text = export_urdf(model, calibrated, layout)
    allowed = set(model.joints) | {b.name for b in layout.blocks if b.kind == "fixed"} | root_child_joints(text)
    changed = set()
    for path, what in differences(model.source_urdf, text):
        parts = path.split("/")
        assert what == "value" and len(parts) == 3 and parts[2].startswith("origin["), (path, what)
        assert parts[2].endswith(("@xyz", "@rpy")), path
        joint = parts[1][len("joint["):-1]
        assert parts[1].startswith("joint[") and joint in allowed, path
        changed.add(joint)
    assert set(model.joints) <= changed


def test_cannot_export_without_urdf():
    model = arm("ur10")
    bare = from_pinocchio(model.pinocchio_model(), ["tool0"])
    layout = error_layout(bare)
    with pytest.raises(ModcalError, match="not loaded from a URDF"):
        export_urdf(bare, bare, layout)
    fo = apply_errors(model, ErrorParameters.zeros(error_layout(model)), mode="first_order")
    with pytest.raises(ModcalError, match="non-rigid"):
        export_urdf(model, fo, error_layout(model))


def test_overlay_and_hash():
    import yaml

    from modcal_pin.export import calibrated_origins, calibration_hash, overlay_yaml

    model = arm("ur10")
    layout = error_layout(model)
    x = ErrorParameters(layout, np.random.default_rng(8).normal(0, 1e-3, layout.size))
    calibrated = apply_errors(model, x)
    document = yaml.safe_load(overlay_yaml(model, calibrated, layout))
    assert set(document["kinematics"]) == set(model.joints) | {"wrist_3_link-tool0_fixed_joint"}
    entry = document["kinematics"]["elbow_joint"]
    assert set(entry) == {"x", "y", "z", "roll", "pitch", "yaw"}
    origin = calibrated_origins(model, calibrated, layout)["elbow_joint"]
    nominal = calibrated_origins(model, model, layout)["elbow_joint"]
    assert entry["z"] == origin[2, 3] and document["nominal"]["elbow_joint"]["z"] == nominal[2, 3] != origin[2, 3]
    digest = calibration_hash(calibrated_origins(model, calibrated, layout))
    assert document["hash"] == digest and digest.startswith("calib_")
    assert digest == calibration_hash(calibrated_origins(model, apply_errors(model, x), layout))
    assert digest != calibration_hash(calibrated_origins(model, model, layout))
