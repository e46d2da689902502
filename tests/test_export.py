"""The calibrated URDF: the user's file with only the calibrated <origin>s changed, losslessly."""

import dataclasses
import difflib
import re

import numpy as np
import pinocchio as pin
import pytest
import yaml
from conftest import arm, dataset, perturbed
from lxml import etree

from modcal_pin.assembly.urdf_writer import origin_attributes
from modcal_pin.engine.error_geometry import ErrorParameters, apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import Problem, identify
from modcal_pin.exceptions import ModcalError
from modcal_pin.output.export import calibrated_origins, export_urdf
from modcal_pin.output.overlay import TINY, overlay_yaml
from modcal_pin.output.urdf_text import apply_edits, origin_edits, scan, top_level_joints
from modcal_pin.robot.loading import from_pinocchio, from_urdf_text
from modcal_pin.robot.spatial import exp6, quaternion_to_matrix, rpy_near, rpy_to_matrix
from modcal_pin.testing import assert_se3_close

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
    <axis xyz="0 1 0"/><limit effort="1" lower="-3" upper="3" velocity="1"/>
    <mimic joint="j2" multiplier="-1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/></joint>
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"/></transmission>
  <gazebo reference="l1"><material>Gazebo/Orange</material></gazebo>
  <my_vendor_tag answer="42">keep me</my_vendor_tag>
</robot>
"""


def differences(a: str, b: str):
    """(path, what) pairs where two XML documents differ, comparing tags, attributes in order, text
    and comments."""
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
    assert any("joint[j2]" in p for p in changed)  # <origin> inserted where there was none
    assert any("joint[tool_joint]" in p for p in changed)  # the tool block
    assert not any("j2b" in p for p in changed)
    for kept in (
        "<!-- a robot with everything",
        "package://rich_description/meshes/base.dae",
        "<transmission",
        "<gazebo",
        '<mimic joint="j2"',
        'my_vendor_tag answer="42">keep me<',
        '<calibration rising="0.1"/>',
        'type="revolute" name="j1"',
    ):
        assert kept in text
    assert text.startswith("<?xml")
    reloaded = from_urdf_text(text, ["tool"])
    q = np.random.default_rng(1).uniform(-3, 3, (20, 2))
    assert_se3_close(reloaded.frame_placements(q), calibrated.frame_placements(q), 1e-12, 1e-12)


@pytest.mark.parametrize("name", ["ur10", "panda", "tiago_no_hand", "kinova"])
def test_zero_errors_export_is_the_input_text(name):
    model = arm(name)
    layout = error_layout(model, offsets=True)
    text = export_urdf(model, apply_errors(model, ErrorParameters.zeros(layout)), layout)
    assert text == model.source_urdf  # byte for byte
    tiny = ErrorParameters(layout, np.full(layout.size, 1e-14))  # every origin within UNCHANGED
    assert export_urdf(model, apply_errors(model, tiny), layout) == model.source_urdf
    reloaded = from_urdf_text(text, model.frames)
    lo, hi = model.joint_limits()
    q = np.random.default_rng(2).uniform(
        np.maximum(lo, -3), np.minimum(hi, 3), (30, model.n_joints)
    )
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
    result = identify(
        Problem(model, dataset(model, 40, seed=1), layout, known_base=True, known_marker=True)
    )
    assert np.max(np.abs(result.fit.parameters.values)) < 1e-12
    reloaded = from_urdf_text(export_urdf(model, result.fit.calibrated, layout), model.frames)
    lo, hi = model.joint_limits()
    q = np.random.default_rng(2).uniform(
        np.maximum(lo, -3), np.minimum(hi, 3), (50, model.n_joints)
    )
    assert_se3_close(reloaded.frame_placements(q), model.frame_placements(q), 1e-12, 1e-12)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_identified_model_round_trips_through_urdf(name):
    model = ROBOTS[name]()
    truth, _ = perturbed(model, seed=3)
    layout = error_layout(model, offsets=True)
    result = identify(
        Problem(model, dataset(truth, 50, seed=4), layout, known_base=True, known_marker=True)
    )
    reloaded = from_urdf_text(export_urdf(model, result.fit.calibrated, layout), model.frames)
    lo, hi = model.joint_limits()
    q = np.random.default_rng(5).uniform(
        np.maximum(lo, -3), np.minimum(hi, 3), (100, model.n_joints)
    )
    assert_se3_close(
        reloaded.frame_placements(q), result.fit.calibrated.frame_placements(q), 1e-9, 1e-9
    )
    assert_se3_close(reloaded.frame_placements(q), truth.frame_placements(q), 1e-9, 1e-9)


def root_child_joints(urdf: str) -> set[str]:
    robot = etree.fromstring(urdf.encode())
    joints = robot.findall("joint")
    children = {j.find("child").get("link") for j in joints}
    roots = [link.get("name") for link in robot.findall("link") if link.get("name") not in children]
    return {j.get("name") for j in joints if j.find("parent").get("link") in roots}


@pytest.mark.parametrize("name", ["ur10", "tiago"])
def test_real_urdfs_change_only_in_calibrated_origins(name):
    frame = {"ur10": "tool0", "tiago": "arm_tool_link"}[name]
    model = arm(name, [frame])
    layout = error_layout(model, offsets=True)
    calibrated = apply_errors(
        model, ErrorParameters(layout, np.random.default_rng(6).normal(0, 1e-3, layout.size))
    )
    text = export_urdf(model, calibrated, layout)
    allowed = (
        set(model.joints)
        | {b.name for b in layout.blocks if b.kind == "fixed"}
        | root_child_joints(text)
    )
    changed = set()
    for path, what in differences(model.source_urdf, text):
        parts = path.split("/")
        assert what == "value" and len(parts) == 3 and parts[2].startswith("origin["), (path, what)
        assert parts[2].endswith(("@xyz", "@rpy")), path
        joint = parts[1][len("joint[") : -1]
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
    from modcal_pin.output.export import calibration_hash

    model = arm("ur10")
    layout = error_layout(model)
    x = ErrorParameters(layout, np.random.default_rng(8).normal(0, 1e-3, layout.size))
    calibrated = apply_errors(model, x)
    document = yaml.safe_load(overlay_yaml(model, calibrated, layout))
    assert set(document["kinematics"]) == set(model.joints) | {"wrist_3_link-tool0_fixed_joint"}
    entry = document["kinematics"]["elbow_joint"]
    assert list(entry) == ["x", "y", "z", "roll", "pitch", "yaw", "quaternion", "correction"]
    assert list(document["nominal"]["elbow_joint"]) == [
        "x",
        "y",
        "z",
        "roll",
        "pitch",
        "yaw",
        "quaternion",
    ]
    origin = calibrated_origins(model, calibrated, layout)["elbow_joint"]
    nominal = calibrated_origins(model, model, layout)["elbow_joint"]
    assert (
        entry["z"] == origin[2, 3]
        and document["nominal"]["elbow_joint"]["z"] == nominal[2, 3] != origin[2, 3]
    )
    digest = calibration_hash(calibrated_origins(model, calibrated, layout))
    assert document["hash"] == digest and digest.startswith("calib_")
    assert digest == calibration_hash(calibrated_origins(model, apply_errors(model, x), layout))
    assert digest != calibration_hash(calibrated_origins(model, model, layout))


# -- text-preserving export ------------------------------------------------------------------------

ORIGIN_VALUES = re.compile(r"""\s+(xyz|rpy)\s*=\s*("[^"]*"|'[^']*')""")


def random_calibration(model, seed, size=1e-3):
    layout = error_layout(model, offsets=True)
    x = ErrorParameters(layout, np.random.default_rng(seed).normal(0, size, layout.size))
    return apply_errors(model, x), layout


def joint_of_line(lines, k):
    """The name of the top-level <joint> whose start tag is the nearest one above line k."""
    for line in reversed(lines[: k + 1]):
        m = re.search(r"""<joint\s[^>]*name\s*=\s*["']([^"']+)["']""", line)
        if m:
            return m.group(1)
    return None


@pytest.mark.parametrize("name", ["ur10", "panda", "tiago_no_hand"])
def test_calibrated_export_changes_only_the_values_of_calibrated_origins(name):
    model = arm(name)
    calibrated, layout = random_calibration(model, seed=11)
    text = export_urdf(model, calibrated, layout)
    old, new = model.source_urdf.splitlines(keepends=True), text.splitlines(keepends=True)
    assert len(old) == len(new) and text.endswith("\n") == model.source_urdf.endswith("\n")
    edited = set(calibrated_origins(model, calibrated, layout))
    touched = set()
    for k, (a, b) in enumerate(zip(old, new)):
        if a == b:
            continue
        assert "<origin" in a and "<origin" in b, (k, a, b)
        assert ORIGIN_VALUES.sub("", a) == ORIGIN_VALUES.sub("", b), (
            k,
            a,
            b,
        )  # only xyz / rpy values differ
        joint = joint_of_line(old, k)
        assert joint in edited, (k, joint)
        touched.add(joint)
    assert touched == edited
    opcodes = [
        op
        for op in difflib.SequenceMatcher(None, old, new, autojunk=False).get_opcodes()
        if op[0] != "equal"
    ]
    assert all(op[0] == "replace" for op in opcodes)
    reloaded = from_urdf_text(text, model.frames)
    lo, hi = model.joint_limits()
    q = np.random.default_rng(12).uniform(
        np.maximum(lo, -3), np.minimum(hi, 3), (40, model.n_joints)
    )
    assert_se3_close(reloaded.frame_placements(q), calibrated.frame_placements(q), 1e-12, 1e-12)


EDGES = """<?xml version='1.0' encoding='utf-8'?>
<!DOCTYPE robot>
<!-- <joint name="j1" type="revolute"><origin xyz="9 9 9"/></joint> -->
<robot name='edges'>
  <link name='base'/>
  <link name='l1'/>
  <link name='l2'/>
  <link name='tool'/>
  <transmission name='t'><type>x</type><joint name='j1'><origin xyz='7 7 7'/></joint></transmission>
  <gazebo><![CDATA[<joint name="j2"><origin xyz="6 6 6"/></joint>]]></gazebo>
  <joint name = 'j1'   type='revolute'>
    <parent link='base'/><child link='l1'/>
    <origin   rpy = '0 0 0.5'
              xyz='0 0 0.2' />
    <axis xyz='0 0 1'/><limit effort='1' lower='-3' upper='3' velocity='1'/>
  </joint>
  <joint name="j2" type="revolute">
    <!-- <origin xyz="5 5 5"/> -->
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="0 1 0"/>
    <limit effort="1" lower="-3" upper="3" velocity="1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="l2"/><child link="tool"/>
    <origin xyz="0.3 0 0"/>
  </joint>
</robot>
"""


def test_quotes_spacing_comments_cdata_missing_origin_and_missing_rpy():
    model = from_urdf_text(EDGES, ["tool"])
    calibrated, layout = random_calibration(model, seed=13)
    text = export_urdf(model, calibrated, layout)
    new = {
        name: origin_attributes(T)
        for name, T in calibrated_origins(model, calibrated, layout).items()
    }
    assert set(new) == {"j1", "j2", "tool_joint"}
    expected = (
        EDGES.replace(
            "<origin   rpy = '0 0 0.5'\n              xyz='0 0 0.2' />",
            f"<origin   rpy = '{new['j1']['rpy']}'\n              xyz='{new['j1']['xyz']}' />",
        )
        .replace(
            '<joint name="j2" type="revolute">',
            '<joint name="j2" type="revolute">\n    <origin '
            f'xyz="{new["j2"]["xyz"]}" rpy="{new["j2"]["rpy"]}"/>',
        )
        .replace(
            '<origin xyz="0.3 0 0"/>',
            f'<origin xyz="{new["tool_joint"]["xyz"]}" rpy="{new["tool_joint"]["rpy"]}"/>',
        )
    )
    assert text == expected
    reloaded = from_urdf_text(text, ["tool"])
    q = np.random.default_rng(14).uniform(-3, 3, (20, 2))
    assert_se3_close(reloaded.frame_placements(q), calibrated.frame_placements(q), 1e-12, 1e-12)
    assert export_urdf(model, model, layout) == EDGES


def test_the_scanner_skips_processing_instructions_and_a_doctype_subset_and_expands_empty_joints():
    text = """<?xml version="1.0"?>
<!DOCTYPE robot [ <!-- <joint name="a"> --> <!ENTITY e "<joint name='a'>">
  <!ATTLIST x y CDATA "]>"> ]>
<robot name="r"><?pi <joint name="a"><origin xyz="1 1 1"/></joint> ?>
  <joint name="a" type="fixed"/>
  <joint name="b&amp;c" type="fixed"><origin rpy='1 2 3'></origin></joint>
</robot>"""
    values = {"xyz": "0.1 0.2 0.3", "rpy": "0.0 0.0 0.5"}
    joints = top_level_joints(text, scan(text))
    assert set(joints) == {"a", "b&c"}
    out = apply_edits(
        text, origin_edits(text, joints["a"], values) + origin_edits(text, joints["b&c"], values)
    )
    assert out == text.replace(
        '<joint name="a" type="fixed"/>',
        '<joint name="a" type="fixed"><origin xyz="0.1 0.2 0.3" rpy="0.0 0.0 0.5"/></joint>',
    ).replace("<origin rpy='1 2 3'>", "<origin rpy='0.0 0.0 0.5' xyz='0.1 0.2 0.3'>")
    etree.fromstring(out.encode())


def test_device_frame_root_is_inserted_before_the_closing_tag_only():
    model = arm("ur10")
    calibrated, layout = random_calibration(model, seed=15)
    T = exp6(np.array([0.5, -0.2, 1.0, 0.1, -0.3, 2.0]))
    attributes = origin_attributes(T)
    block = (
        '\n  <link name="tracker"/>\n  <joint name="tracker_to_world" type="fixed">'
        '\n    <parent link="tracker"/>\n    <child link="world"/>'
        f'\n    <origin xyz="{attributes["xyz"]}" rpy="{attributes["rpy"]}"/>\n  </joint>'
    )
    for robot, base in (
        (calibrated, export_urdf(model, calibrated, layout)),
        (model, model.source_urdf),
    ):
        at = len(base[: base.rindex("</robot>")].rstrip())  # after the last top-level element
        text = export_urdf(model, robot, layout, device_frame=T, device_link="tracker")
        assert text == base[:at] + block + base[at:]
    reloaded = from_urdf_text(export_urdf(model, calibrated, layout, device_frame=T), ["tool0"])
    q = np.random.default_rng(16).uniform(-3, 3, (20, 6))
    assert_se3_close(reloaded.frame_placements(q), T @ calibrated.frame_placements(q), 1e-12, 1e-12)
    with pytest.raises(ModcalError, match="already has a link or joint named 'world'"):
        export_urdf(model, calibrated, layout, device_frame=T, device_link="world")


def test_export_errors_name_the_problem():
    model = from_urdf_text(RICH, ["tool"])
    calibrated, layout = random_calibration(model, seed=17)
    with pytest.raises(ModcalError, match="cannot parse the nominal URDF"):
        export_urdf(
            dataclasses.replace(model, source_urdf=RICH.replace("</robot>", "")), calibrated, layout
        )
    renamed = dataclasses.replace(
        model, source_urdf=RICH.replace('name="tool_joint"', 'name="other"')
    )
    with pytest.raises(ModcalError, match="'tool_joint' is not a <joint> of the URDF"):
        export_urdf(renamed, calibrated, layout)
    two_roots = dataclasses.replace(
        model,
        source_urdf=RICH.replace('<link name="tool"/>', '<link name="tool"/><link name="x"/>'),
    )
    with pytest.raises(ModcalError, match="2 root links"):
        export_urdf(two_roots, calibrated, layout, device_frame=np.eye(4))


# -- the overlay -----------------------------------------------------------------------------------
def entry_matrix(entry, rotation="rpy"):
    T = np.eye(4)
    T[:3, 3] = entry["x"], entry["y"], entry["z"]
    T[:3, :3] = (
        rpy_to_matrix(np.array([entry["roll"], entry["pitch"], entry["yaw"]]))
        if rotation == "rpy"
        else quaternion_to_matrix(np.array(entry["quaternion"]))
    )
    return T


def both_families(R, reference):
    """The two exact rpy triples of R (Pinocchio's and its flip), each wrapped nearest the
    reference."""
    r, p, y = pin.rpy.matrixToRpy(R)
    out = []
    for c in (np.array([r, p, y]), np.array([r + np.pi, np.pi - p, y + np.pi])):
        out.append(c + 2 * np.pi * np.round((reference - c) / (2 * np.pi)))
    return out


def test_overlay_rpy_stays_near_the_nominal_at_gimbal_lock():
    model = arm("ur10")
    layout = error_layout(model, offsets=True)
    nominal_rpy = np.array(
        [0.0, 1.57079632679, 0.0]
    )  # shoulder_lift_joint in the URDF: gimbal lock
    for component in ("ry", "dq", "rx", "rz", "random"):
        x = (
            ErrorParameters(layout, np.random.default_rng(18).normal(0, 1e-3, layout.size))
            if component == "random"
            else ErrorParameters.from_dict(layout, {f"shoulder_lift_joint.{component}": 1e-3})
        )
        calibrated = apply_errors(model, x)
        document = yaml.safe_load(overlay_yaml(model, calibrated, layout))
        entry, nominal = (
            document["kinematics"]["shoulder_lift_joint"],
            document["nominal"]["shoulder_lift_joint"],
        )
        rpy = np.array([entry["roll"], entry["pitch"], entry["yaw"]])
        assert np.allclose(
            [nominal["roll"], nominal["pitch"], nominal["yaw"]], nominal_rpy, atol=1e-12
        )
        T = calibrated_origins(model, calibrated, layout)["shoulder_lift_joint"]
        assert np.max(np.abs(rpy_to_matrix(rpy) - T[:3, :3])) < 1e-12  # exact
        best = min(np.linalg.norm(c - nominal_rpy) for c in both_families(T[:3, :3], nominal_rpy))
        assert np.linalg.norm(rpy - nominal_rpy) <= best + 1e-12  # the nearest exact triple
        if component in ("ry", "dq", "rx"):  # directions an rpy change near the nominal can express
            assert np.max(np.abs(rpy - nominal_rpy)) < 1.01e-3, (component, rpy)
    # Pinocchio's own reading jumps by pi in roll and yaw for the pitch error:
    calibrated = apply_errors(
        model, ErrorParameters.from_dict(layout, {"shoulder_lift_joint.ry": 1e-3})
    )
    T = calibrated_origins(model, calibrated, layout)["shoulder_lift_joint"]
    assert abs(pin.rpy.matrixToRpy(T[:3, :3])[0]) > 3


def test_rpy_near_picks_the_exact_triple_nearest_the_reference():
    rng = np.random.default_rng(19)
    for _ in range(200):
        rpy = rng.uniform(-7, 7, 3)
        if abs(np.cos(rpy[1])) < 1e-3:
            continue
        R = rpy_to_matrix(rpy)
        near = rpy_near(
            R, rpy + rng.normal(0, 1e-3, 3)
        )  # continuity: the generating triple, turns included
        assert np.allclose(near, rpy, atol=1e-9), (rpy, near)
        assert np.max(np.abs(rpy_to_matrix(near) - R)) < 1e-12
    for pitch in (np.pi / 2, -np.pi / 2):  # exact gimbal lock: the roll/yaw split nearest
        R = rpy_to_matrix(np.array([0.3, pitch, 0.5]))
        near = rpy_near(R, np.array([0.1, pitch, 0.2]))
        assert np.max(np.abs(rpy_to_matrix(near) - R)) < 1e-12
        assert np.allclose(
            near, [0.05, pitch, 0.25] if pitch > 0 else [0.35, pitch, 0.45], atol=1e-9
        ), near


def test_overlay_quaternion_and_correction_rebuild_the_origins():
    model = arm("tiago_no_hand")
    calibrated, layout = random_calibration(model, seed=20)
    base = exp6(np.array([1.0, 2.0, 0.5, 0.3, -0.2, 2.5]))
    marker = exp6(np.array([0.01, 0.0, 0.05, 0.0, 0.0, 0.0]))
    registration = {"base": base, "markers": {"arm_tool_link": marker}}
    document = yaml.safe_load(overlay_yaml(model, calibrated, layout, registration))
    assert list(document) == ["robot", "hash", "units", "kinematics", "nominal", "registration"]
    new, old = (
        calibrated_origins(model, calibrated, layout),
        calibrated_origins(model, model, layout),
    )
    assert set(document["kinematics"]) == set(document["nominal"]) == set(new)
    for name, entry in document["kinematics"].items():
        nominal = document["nominal"][name]
        assert entry["quaternion"][3] >= 0 and nominal["quaternion"][3] >= 0
        for rotation in ("rpy", "quaternion"):
            assert np.max(np.abs(entry_matrix(entry, rotation) - new[name])) < 1e-12, (
                name,
                rotation,
            )
            assert np.max(np.abs(entry_matrix(nominal, rotation) - old[name])) < 1e-12, (
                name,
                rotation,
            )
        rebuilt = old[name] @ exp6(np.array(entry["correction"]))
        assert np.max(np.abs(rebuilt - new[name])) < 1e-12, name
        assert np.max(np.abs(entry["correction"])) < 0.01
    for entry, T in (
        (document["registration"]["device_frame"], base),
        (document["registration"]["markers"]["arm_tool_link"], marker),
    ):
        assert set(entry) == {"x", "y", "z", "roll", "pitch", "yaw", "quaternion"}
        for rotation in ("rpy", "quaternion"):
            assert np.max(np.abs(entry_matrix(entry, rotation) - T)) < 1e-12


FLOAT = re.compile(r"-?\d+\.\d*(?:e[-+]\d+)?")


@pytest.mark.parametrize("size", [0.0, 1e-3])
def test_overlay_numbers_have_no_negative_zero_or_rounding_noise(size):
    model = arm("panda")
    calibrated, layout = random_calibration(model, seed=21, size=size)
    text = overlay_yaml(
        model, calibrated, layout, {"base": np.eye(4), "markers": {"panda_hand_tcp": np.eye(4)}}
    )
    assert not re.search(r"-0\.0(?![\d])", text)
    numbers = [float(v) for v in FLOAT.findall(text.split("kinematics:", 1)[1])]
    assert numbers and all(v == 0.0 or abs(v) >= TINY for v in numbers)
    document = yaml.safe_load(text)
    if size == 0.0:
        assert all(entry["correction"] == [0.0] * 6 for entry in document["kinematics"].values())
        assert document["kinematics"] == {
            name: {**entry, "correction": [0.0] * 6} for name, entry in document["nominal"].items()
        }
    assert "quaternion: [" in text and "correction: [" in text  # one-line lists
