"""Self-collision: the URDF's collision geometry, the pairs checked, clearance, SRDF, and the
planning commands that keep colliding configurations out."""

import logging
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

from modcal_pin.assembly.compiler import aim_to_urdf
from modcal_pin.cli import main
from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.measurements.configuration_files import read_configurations
from modcal_pin.robot.collisions import CollisionRule, SelfCollisions, collision_geometry
from modcal_pin.robot.loading import example_robot_data_urdf, from_urdf_text, load_model

ARM = Path(__file__).resolve().parents[1] / "examples" / "modular_6r.yaml"

# base (a 0.2 m cube at the origin) - j1 - bare (no geometry) - j2 - arm (a cube on the base's
# top face) - j3 (prismatic along x) - slider (a 0.1 m cube whose face nearest the base is
# 0.35 + s from it, s the value of j3)
SLIDER_URDF = """<robot name="slider">
  <link name="base">{base}</link>
  <link name="bare"/>
  <link name="arm">{arm}</link>
  <link name="slider">{slider}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="bare"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="bare"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j3" type="prismatic"><parent link="arm"/><child link="slider"/>
    <origin xyz="0 0 0.15"/><axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.1" effort="1" velocity="1"/></joint>
</robot>"""


def _box(size, xyz, collision=True):
    geometry = f'<geometry><box size="{size} {size} {size}"/></geometry>'
    origin = f'<origin xyz="{xyz}"/>'
    text = f"<visual>{origin}{geometry}</visual>"
    return text + (f"<collision>{origin}{geometry}</collision>" if collision else "")


def slider_robot(collision=True):
    return from_urdf_text(
        SLIDER_URDF.format(
            base=_box(0.2, "0 0 0", collision),
            arm=_box(0.1, "0 0 0.15", collision),
            slider=_box(0.1, "0.5 0 -0.15", collision),
        ),
        ["slider"],
    )


def at(s):
    return np.array([[0.0, 0.0, s]])


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def ur10():
    return load_model("ur10", ["tool0"])


@pytest.fixture(scope="module")
def arm6(tmp_path_factory):
    path = tmp_path_factory.mktemp("arm6") / "arm6.urdf"
    path.write_text(aim_to_urdf(ARM).urdf)
    return path


def test_the_slider_distances_and_the_clearance():
    check = SelfCollisions.of(slider_robot(), CollisionRule(clearance_m=0.005))
    # base-arm meet through the bare joint and arm-slider through j3: adjacent, not checked
    assert check.pairs == [("base", "slider")]
    assert sorted(check.excluded["adjacent"]) == [("arm", "slider"), ("base", "arm")]
    (closest,) = check.closest(at(-0.2))
    assert closest.links == ("base", "slider") and closest.distance_m == pytest.approx(0.15)
    assert not check.colliding(at(0.1))[0] and not check.colliding(at(-0.34))[0]
    assert check.colliding(at(-0.347))[0]  # 3 mm apart, inside the 5 mm clearance
    assert not SelfCollisions.of(slider_robot(), CollisionRule(0.002)).colliding(at(-0.347))[0]
    deep = SelfCollisions.of(slider_robot(), CollisionRule(0.0))
    assert not deep.colliding(at(-0.347))[0] and deep.colliding(at(-0.36))[0]
    (inside,) = deep.closest(at(-0.36))
    assert inside.distance_m == pytest.approx(-0.01, abs=1e-6)  # the boxes overlap by 10 mm
    mask = check.colliding(np.array([[0, 0, s] for s in (-0.5, -0.4, -0.3, 0.0)]))
    assert mask.tolist() == [True, True, False, False]


def test_a_pair_near_at_zero_is_checked_for_contact_only():
    check = SelfCollisions.of(slider_robot(), CollisionRule(clearance_m=0.4))
    assert check.contact_only == [("base", "slider")]  # 0.35 m apart at zero, < 0.4 m
    assert not check.colliding(at(0.0))[0] and not check.colliding(at(-0.3))[0]
    assert check.colliding(at(-0.36))[0]


def test_srdf_disabled_pairs_are_not_checked(tmp_path):
    srdf = tmp_path / "slider.srdf"
    srdf.write_text(
        '<robot name="slider"><disable_collisions link1="slider" link2="base" '
        'reason="Never"/></robot>'
    )
    check = SelfCollisions.of(slider_robot(), CollisionRule(0.0, srdf))
    assert check.pairs == [] and check.excluded["srdf"] == [("base", "slider")]
    assert not check.colliding(at(-0.45))[0]
    srdf.write_text('<robot><disable_collisions link1="slider" link2="elbow"/></robot>')
    with pytest.raises(UnknownNameError, match="'elbow' is not a link of this robot"):
        SelfCollisions.of(slider_robot(), CollisionRule(0.0, srdf))
    with pytest.raises(ModcalError, match="cannot read the SRDF"):
        SelfCollisions.of(slider_robot(), CollisionRule(0.0, tmp_path / "missing.srdf"))


def test_no_collision_geometry_is_a_warning(caplog):
    with caplog.at_level(logging.WARNING, logger="modcal_pin"):
        assert SelfCollisions.of(slider_robot(collision=False)) is None
    assert "URDF has no collision geometry; poses are not checked for self-collision" in (
        caplog.text
    )


@pytest.mark.parametrize("clearance", [-0.001, float("nan"), "5", True])
def test_bad_clearances(clearance):
    with pytest.raises(InvalidValueError, match="clearance"):
        CollisionRule(clearance_m=clearance)


def test_ur10_folded_onto_itself_collides_and_stretched_does_not(ur10):
    geometry = collision_geometry(ur10)
    assert geometry.ngeoms == 8  # base, shoulder, upper arm, forearm, 3 wrists, ee: meshes found
    check = SelfCollisions.of(ur10)
    assert not any(check.excluded["in contact at zero"])  # adjacency alone clears the zero pose
    assert check.excluded["adjacent"] == [
        ("base_link", "shoulder_link"),
        ("shoulder_link", "upper_arm_link"),
        ("upper_arm_link", "forearm_link"),
        ("forearm_link", "wrist_1_link"),
        ("wrist_1_link", "wrist_2_link"),
        ("wrist_2_link", "wrist_3_link"),
        ("wrist_2_link", "ee_link"),  # ee_link is merged into wrist_3's body
    ]
    assert check.excluded["one body"] == [("wrist_3_link", "ee_link")]
    pm = ur10.pinocchio_model()
    zero_stretched = np.array([[0, 0, 0, 0, 0, 0], [0, -np.pi / 2, 0, -np.pi / 2, 0, 0]])
    assert check.colliding(zero_stretched).tolist() == [False, False]
    folded = np.array([[0, -np.pi / 2, 3.0, 0, 0, 0], [0, -np.pi / 2, -3.0, 0, 0, 0]])
    assert check.colliding(folded).tolist() == [True, True]  # the wrist into the upper arm
    assert all(c.distance_m <= 0 for c in check.closest(folded))
    # the adjacent pairs left out would collide at zero: the shoulder sits in the upper arm
    data, gdata = pm.createData(), geometry.createData()
    names = [g.name for g in geometry.geometryObjects]
    geometry.addCollisionPair(
        pin.CollisionPair(names.index("shoulder_link_0"), names.index("upper_arm_link_0"))
    )
    gdata = geometry.createData()
    assert pin.computeCollisions(pm, data, geometry, gdata, pin.neutral(pm), True)


def test_panda_zero_pose_and_its_srdf():
    panda = load_model("panda", ["panda_hand"])
    path, _ = example_robot_data_urdf("panda")
    srdf = Path(path).parents[1] / "srdf" / "panda.srdf"
    plain = SelfCollisions.of(panda, CollisionRule(0.005))
    with_srdf = SelfCollisions.of(panda, CollisionRule(0.005, srdf))
    zero = np.zeros((1, panda.n_joints))
    assert not plain.colliding(zero)[0] and not with_srdf.colliding(zero)[0]
    disabled = {frozenset(p) for p in with_srdf.excluded["srdf"]}
    assert {frozenset(p) for p in plain.excluded["in contact at zero"]} <= disabled
    assert len(with_srdf.pairs) < len(plain.pairs)


def _shape(element):
    """A visual's or collision's origin and shape: (tag, attributes) of each."""
    return [
        (e.tag, dict(e.attrib))
        for e in element.iterdescendants()
        if e.tag not in ("material", "color")
    ]


def test_compiled_aims_carry_collision_geometry(arm6):
    root = etree.parse(str(arm6)).getroot()
    for link in root.iter("link"):
        visuals = [_shape(v) for v in link.iter("visual")]
        collisions = [_shape(c) for c in link.iter("collision")]
        assert visuals == collisions  # the templates' primitives, in both
    model = load_model(arm6, ["flange_ee"])
    check = SelfCollisions.of(model)
    assert check is not None and len(check.pairs) > 20
    assert not check.colliding(np.zeros((1, 6)))[0]


def test_select_poses_chooses_no_colliding_pose(arm6, tmp_path, capsys):
    model = load_model(arm6, ["flange_ee"])
    check = SelfCollisions.of(model, CollisionRule(0.005))
    common = ["select-poses", arm6, "--tool", "flange_ee", "--choose", "12", "--candidates", "300"]
    code, out, err = run(capsys, *common, "--table", "", "-o", tmp_path / "p.csv")
    assert code == 0, err
    assert "clear of the robot itself by 5 mm" in out
    assert not check.colliding(read_configurations(tmp_path / "p.csv", model)).any()
    code, out, err = run(
        capsys, *common, "--table", "", "--no-self-collision", "-o", tmp_path / "unchecked.csv"
    )
    assert code == 0, err
    unchecked = read_configurations(tmp_path / "unchecked.csv", model)
    colliding = np.flatnonzero(check.colliding(unchecked))
    assert len(colliding) > 0  # without the check the plan has colliding poses
    code, out, err = run(
        capsys, "score-poses", arm6, tmp_path / "unchecked.csv", "--tool", "flange_ee"
    )
    assert code == 0, err
    assert f"self-collision: {len(colliding)} of 12 configurations collide" in out
    listed = [int(line.split()[1][:-1]) - 1 for line in out.splitlines() if "  row " in line]
    assert listed == colliding.tolist()


def test_select_poses_warns_without_collision_geometry(tmp_path, capsys):
    bare = tmp_path / "bare.urdf"
    bare.write_text(
        SLIDER_URDF.format(
            base=_box(0.2, "0 0 0", False),
            arm=_box(0.1, "0 0 0.15", False),
            slider=_box(0.1, "0.5 0 -0.15", False),
        )
    )
    argv = ["select-poses", bare, "--tool", "slider", "--choose", "3", "--candidates", "50"]
    code, out, err = run(capsys, *argv, "--table", "", "-o", tmp_path / "p.csv")
    assert code == 0, err
    assert "URDF has no collision geometry; poses are not checked for self-collision" in err
    assert "candidates: not checked for self-collision" in out


@pytest.mark.parametrize("clearance", ["-1", "x", "nan"])
def test_bad_clearance_is_a_one_line_error(clearance, tmp_path, capsys):
    code, out, err = run(
        capsys, "select-poses", "ur10", "--tool", "tool0", "--choose", "3",
        "--clearance", clearance, "-o", tmp_path / "p.csv",
    )  # fmt: skip
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert f"--clearance {clearance!r}" in err and not (tmp_path / "p.csv").exists()


def test_bad_srdf_is_a_one_line_error(tmp_path, capsys):
    srdf = tmp_path / "x.srdf"
    srdf.write_text('<robot><disable_collisions link1="base_link" link2="nowhere"/></robot>')
    code, out, err = run(
        capsys, "select-poses", "ur10", "--tool", "tool0", "--choose", "3",
        "--srdf", srdf, "-o", tmp_path / "p.csv",
    )  # fmt: skip
    assert code == 1 and len(err.strip().splitlines()) == 1 and "'nowhere'" in err, err


def test_the_command_lines_default_clearance_is_the_librarys():
    from modcal_pin.cli.planning_grammar import DEFAULT_CLEARANCE_MM
    from modcal_pin.robot.collisions import DEFAULT_CLEARANCE_M

    assert DEFAULT_CLEARANCE_MM * 1e-3 == DEFAULT_CLEARANCE_M
