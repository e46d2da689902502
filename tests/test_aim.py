"""AIM loading, validation and compilation to URDF / Pinocchio (issue 3)."""

from __future__ import annotations

import copy
import dataclasses
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from modcal_pin.assembly.aim_files import Port, load_assembly, parse_port
from modcal_pin.assembly.compiler import aim_to_urdf, compile_assembly
from modcal_pin.engine.error_model import apply_errors, error_layout
from modcal_pin.engine.identify import Problem, evaluate, identify
from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.loading import from_urdf_text

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
EXAMPLE_FILES = (
    "paper_example1.yaml",
    "paper_scara.yaml",
    "paper_figure5.yaml",
    "scara_keyed.yaml",
)
PAPER = json.loads((Path(__file__).parent / "data" / "aim" / "paper_aims.json").read_text())
CHECK_URDF = Path(sys.executable).parent / "check_urdf"


def matrix(name: str) -> dict:
    return yaml.safe_load((EXAMPLES / name).read_text())


def si(T_mm) -> np.ndarray:
    T = np.array(T_mm, dtype=float)
    T[..., :3, 3] *= 1e-3
    return T


def table_values(case: dict) -> np.ndarray:
    """The paper's table joint angles for the movable joints (prismatic mm -> m)."""
    return np.array(
        [
            q * (1e-3 if t == "P" else 1.0)
            for q, t in zip(case["q_table"], case["joint_types"])
            if t != "V"
        ]
    )


# -- loading ---------------------------------------------------------------------------------------
def test_matrix_form_loads_the_paper_scara():
    a = load_assembly(EXAMPLES / "paper_scara.yaml")
    aim = PAPER["example2"]["aim"]
    assert a.name == "paper_scara"
    assert a.modules == tuple(aim["rows_links"]) and a.joints == tuple(aim["cols_joints"])
    assert a.module_types == tuple(aim["link_types"]) and a.joint_types == tuple(aim["joint_types"])
    for i, row in enumerate(aim["entries"]):
        assert [str(p) if p else "0" for p in a.ports[i]] == row
    assert a.parents == (-1, 0, 1, 2, 3, 4, 5) and a.leaves == (6,)


def test_keyed_form_equals_the_matrix_form():
    matrix_form = load_assembly(EXAMPLES / "paper_scara.yaml")
    keyed = load_assembly(EXAMPLES / "scara_keyed.yaml")
    assert keyed.modules[:2] == ("base", "column") and keyed.joints[0] == "j1"
    assert keyed.module_types == matrix_form.module_types and keyed.ports == matrix_form.ports
    a, b = compile_assembly(matrix_form), compile_assembly(keyed)
    for da, db in zip(a.dyads, b.dyads):
        assert (
            da.type == db.type
            and np.array_equal(da.T0, db.T0)
            and np.array_equal(da.twist, db.twist)
        )
    assert b.leaf_frames == ("tool_ee",) and b.movable_joints == ("j1", "j2", "j3", "j4")


def test_augmented_paper_matrix_json_and_round_trips(tmp_path):
    plain = load_assembly(EXAMPLES / "paper_example1.yaml")
    augmented = {
        "name": "paper_example1",
        "aim": [
            ["(z,x)", 0, "Lr1 (base)"],
            ["(-x,y)", "(z,y)", "Lr1"],
            [0, "(-z,x)", "Lc2"],
            ["Jr1", "Jr2", 0],
        ],
    }
    assert load_assembly(augmented) == plain
    path = tmp_path / "paper_example1.json"
    path.write_text(json.dumps(matrix("paper_example1.yaml")))
    assert load_assembly(path) == plain
    # port vectors as pairs, '+' signs and spaces are the same ports
    pairs = matrix("paper_example1.yaml")
    pairs["aim"] = [[["+z", "x"], 0], [["-x", "+y"], "( z , y )"], ["0", "(-z,+x)"]]
    assert load_assembly(pairs) == plain


def test_port_parsing():
    assert parse_port("(z,-y)") == Port("+z", "-y") and str(Port("+z", "-y")) == "(z,-y)"
    assert parse_port(0) is None and parse_port("0") is None and parse_port(None) is None
    assert np.array_equal(parse_port("(-x,z)").a, [-1, 0, 0]) and np.array_equal(
        parse_port("(-x,z)").b, [0, 0, 1]
    )


def test_assembly_is_immutable_and_compiled_arrays_read_only():
    compiled = aim_to_urdf(EXAMPLES / "paper_example1.yaml")
    with pytest.raises(dataclasses.FrozenInstanceError):
        compiled.assembly.name = "x"
    with pytest.raises(ValueError):
        compiled.dyads[0].T0[0, 0] = 2.0
    with pytest.raises(ValueError):
        compiled.dyads[0].twist[0] = 2.0


# -- the paper's robots ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "case, file", [("example1", "paper_example1.yaml"), ("example2", "paper_scara.yaml")]
)
def test_dyads_equal_the_paper_chains(case, file):
    compiled = aim_to_urdf(EXAMPLES / file)
    chain = PAPER[case]
    assert [d.name for d in compiled.dyads] == chain["aim"]["cols_joints"]
    kinds = {"R": "revolute", "P": "prismatic", "V": "fixed"}
    for dyad, T0, twist, kind in zip(
        compiled.dyads, chain["T0_nominal"], chain["twists"], chain["joint_types"]
    ):
        assert dyad.type == kinds[kind]
        np.testing.assert_allclose(dyad.T0, si(T0), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(dyad.twist, twist)


@pytest.mark.parametrize(
    "case, file",
    [
        ("example1", "paper_example1.yaml"),
        ("example2", "paper_scara.yaml"),
        ("example2", "scara_keyed.yaml"),
    ],
)
def test_pinocchio_fk_at_the_table_angles_equals_the_paper(case, file):
    compiled = aim_to_urdf(EXAMPLES / file)
    model = from_urdf_text(compiled.urdf, compiled.leaf_frames)
    assert len(compiled.leaf_frames) == 1
    T = model.frame_placements(table_values(PAPER[case]))[0]
    paper = si(PAPER[case]["paper_nominal"])
    # the paper prints 6 decimals of rotation and 3 of millimetres: that is the precision to match
    assert np.abs(T[:3, :3] - paper[:3, :3]).max() < 1e-6
    assert np.abs(T[:3, 3] - paper[:3, 3]).max() < 1e-3 * 1e-3


def test_figure5_is_a_tree_with_three_leaves_and_the_port_rule_dyads():
    compiled = aim_to_urdf(EXAMPLES / "paper_figure5.yaml")
    a = compiled.assembly
    assert compiled.leaf_frames == ("v1_ee", "v6_ee", "v7_ee")
    for branch in PAPER["figure5"]["branches"]:
        rows = [a.modules.index(m) for m in branch]
        assert all(a.parents[child] == parent for parent, child in zip(rows, rows[1:]))
    for dyad, expected in zip(compiled.dyads, PAPER["figure5"]["dyads_by_port_rule"]):
        assert (dyad.name, dyad.connector, dyad.parent, dyad.child) == (
            expected["joint"],
            expected["type"],
            expected["parent"],
            expected["child"],
        )
        assert (str(dyad.parent_port), str(dyad.child_port)) == (
            expected["parent_port"],
            expected["child_port"],
        )
        np.testing.assert_array_equal(dyad.T0[:3, :3], expected["R_parent_child"])
        np.testing.assert_array_equal(dyad.twist, expected["twist_in_child_frame"])
        direction = dyad.T0[:3, 3] / np.linalg.norm(dyad.T0[:3, 3])
        np.testing.assert_array_equal(direction, expected["translation_direction_in_parent"])
    model = from_urdf_text(compiled.urdf, compiled.leaf_frames)
    assert model.joints == ("e1", "e4", "e5", "e7")
    assert model.joint_kinds == ("prismatic", "revolute", "revolute", "prismatic")


def _yourdfpy_poses(text: str, joints, values, frames) -> np.ndarray:
    import yourdfpy

    robot = yourdfpy.URDF.load(
        io.BytesIO(text.encode("utf-8")),
        load_meshes=False,
        build_scene_graph=True,
        build_collision_scene_graph=False,
        load_collision_meshes=False,
    )
    out = np.empty((len(values), len(frames), 4, 4))
    for n, q in enumerate(values):
        robot.update_cfg(dict(zip(joints, q)))
        for k, frame in enumerate(frames):
            out[n, k] = robot.get_transform(frame)
    return out


@pytest.mark.parametrize("file", EXAMPLE_FILES)
def test_yourdfpy_agrees_with_pinocchio_and_check_urdf_accepts(file, tmp_path):
    compiled = aim_to_urdf(EXAMPLES / file)
    model = from_urdf_text(compiled.urdf, compiled.leaf_frames)
    values = random_configurations(model, 8, np.random.default_rng(3))
    theirs = _yourdfpy_poses(compiled.urdf, model.joints, values, compiled.leaf_frames)
    for k, frame in enumerate(compiled.leaf_frames):
        ours = model.frame_placements(values, frame)
        assert np.abs(ours - theirs[:, k]).max() < 1e-12
    path = tmp_path / "robot.urdf"
    path.write_text(compiled.urdf)
    result = subprocess.run(
        [str(CHECK_URDF), str(path)], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0 and "Successfully Parsed XML" in result.stdout, (
        result.stdout + result.stderr
    )


def test_robot_names_are_free_text():
    data = matrix("paper_example1.yaml")
    data["name"] = 'arm--<one> & "two"'
    compiled = compile_assembly(load_assembly(data))
    assert from_urdf_text(compiled.urdf, compiled.leaf_frames).name == data["name"]


def test_urdf_is_deterministic_and_named_after_the_aim():
    a, b = aim_to_urdf(EXAMPLES / "paper_scara.yaml"), aim_to_urdf(EXAMPLES / "paper_scara.yaml")
    assert a.urdf == b.urdf
    from lxml import etree

    root = etree.fromstring(a.urdf.encode())
    assert [link.get("name") for link in root.iter("link")] == [f"v{i}" for i in range(7)] + [
        "v6_ee"
    ]
    joints = {j.get("name"): j.get("type") for j in root.iter("joint")}
    assert joints == {
        "e1": "revolute",
        "e2": "fixed",
        "e3": "revolute",
        "e4": "fixed",
        "e5": "revolute",
        "e6": "prismatic",
        "v6_ee_joint": "fixed",
    }
    limit = root.find("joint[@name='e6']/limit")
    assert (float(limit.get("lower")), float(limit.get("upper"))) == (0.0, 0.2)
    limit = root.find("joint[@name='e1']/limit")
    assert (float(limit.get("lower")), float(limit.get("upper"))) == (-np.pi, np.pi)
    # links carry the module's mass plus the connectors riding on them
    masses = {
        link.get("name"): float(link.find("inertial/mass").get("value"))
        for link in root.iter("link")
        if link.find("inertial") is not None
    }
    assert masses["v0"] == 6.0 and masses["v1"] == pytest.approx(4.0 + 0.3)


def test_an_actuated_module_may_face_its_parent():
    """A revolute module whose rotating socket points back to the base: same rule, axis -a_c."""
    a = load_assembly(
        {
            "links": ["Lc1", "Lr1", "Lc1"],
            "joints": ["Jr1", "Jv1"],
            "aim": [["(x,z)", 0], ["(z,x)", "(x,y)"], [0, "(-x,y)"]],
        }
    )
    compiled = compile_assembly(a)
    d = compiled.dyads[0]
    np.testing.assert_array_equal(d.twist, [0, 0, 0, 0, 0, -1])
    np.testing.assert_array_equal(d.T0[:3, 3], [0.35, 0, 0])
    assert (d.lower, d.upper, d.effort) == (-np.pi, np.pi, 150.0)
    model = from_urdf_text(compiled.urdf, compiled.leaf_frames)
    # the child's -z (its axis) is world +x; v2 starts 0.35 above v1 (v1's +x is world +z)
    T = model.frame_placements([[0.4]])[0]
    np.testing.assert_allclose(
        T[:3, 3], [0.35, -0.35 * np.sin(0.4), 0.35 * np.cos(0.4)], atol=1e-12
    )


# -- bad AIMs: one test per defect -----------------------------------------------------------------
def scara() -> dict:
    return copy.deepcopy(matrix("paper_scara.yaml"))


def raises(data, error, *fragments, compile_=True):
    with pytest.raises(error) as info:
        assembly = load_assembly(data)
        if compile_:
            compile_assembly(assembly)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, message
    assert isinstance(info.value, ModcalError)
    return message


def test_unknown_module_type():
    data = scara()
    data["links"][3] = "Lx1"
    raises(data, UnknownNameError, "row 3 (v3, Lx1)", "unknown module type 'Lx1'", "Lc1, Lc2, Lp1")


def test_unknown_connector_type():
    data = scara()
    data["joints"][1] = "Jq1"
    raises(data, UnknownNameError, "column 2 (e2, Jq1)", "unknown connector type 'Jq1'", "Jv1")


@pytest.mark.parametrize("row, column, value, count", [(2, 0, "(x,y)", 3), (1, 0, 0, 1)])
def test_joint_column_without_two_entries(row, column, value, count):
    data = scara()
    data["aim"][row][column] = value
    raises(
        data,
        InvalidValueError,
        "column 1 (e1, Jr1)",
        f"has {count} {'entry' if count == 1 else 'entries'} ",
        "exactly two",
    )


def test_socket_used_twice():
    data = scara()
    data["aim"][1][1] = "(-x,z)"  # v1's -x socket already takes e1
    raises(
        data,
        InvalidValueError,
        "row 1 (v1, Lc1)",
        "socket -x",
        "column 1 (e1, Jr1)",
        "column 2 (e2, Jv1)",
        "one connector",
    )


@pytest.mark.parametrize("value", ["(z;y)", "z,y", "(w,x)", "(z,y,x)", "(zz,y)", True, 1.5, ["z"]])
def test_malformed_port_vector(value):
    data = scara()
    data["aim"][0][0] = value
    raises(data, InvalidValueError, "row 0 (v0), column 1 (e1)", "malformed", "x, -x, y, -y, z, -z")


@pytest.mark.parametrize("value", ["(z,-z)", "(y,y)", ["-x", "x"]])
def test_non_perpendicular_port_vector(value):
    data = scara()
    data["aim"][0][0] = value
    raises(data, InvalidValueError, "row 0 (v0), column 1 (e1)", "not perpendicular")


def test_connector_size_does_not_fit():
    data = scara()
    data["joints"][0] = "Jr2"  # an adapter between two large modules
    raises(
        data,
        InvalidValueError,
        "column 1 (e1, Jr2)",
        "joins a large and a small module",
        "row 0 (v0, Lr1) is large",
        "row 1 (v1, Lc1) is large",
        "allowed here: Jr1",
    )


def test_actuated_connector_on_fixed_sockets():
    data = scara()
    data["joints"][1] = "Jr1"  # e2 joins Lc1 +z and Lr1 -y: both fixed
    raises(
        data,
        InvalidValueError,
        "column 2 (e2, Jr1)",
        "revolute joint",
        "rotating socket (+z)",
        "socket +z is fixed",
        "socket -y is fixed",
    )


def test_prismatic_connector_on_a_rotating_socket():
    data = scara()
    data["joints"][0] = "Jp1"  # e1 sits on the rotating socket of v0 (Lr1)
    raises(
        data,
        InvalidValueError,
        "column 1 (e1, Jp1)",
        "prismatic joint",
        "socket +z is revolute (actuated)",
    )


def test_virtual_connector_on_an_actuated_socket():
    data = scara()
    data["joints"][0] = "Jv1"
    raises(
        data,
        InvalidValueError,
        "column 1 (e1, Jv1)",
        "virtual (fixed)",
        "socket +z is revolute (actuated)",
    )


def test_disconnected_module():
    data = matrix("paper_example1.yaml")
    data["links"].append("Lc2")
    data["aim"].append([0, 0])
    raises(
        data, InvalidValueError, "row 3 (v3, Lc2)", "not connected to the base v0", compile_=False
    )


def test_disconnected_pair_of_modules():
    data = {
        "links": ["Lc1", "Lc1", "Lc1", "Lc1"],
        "joints": ["Jv1", "Jv1"],
        "aim": [["(x,y)", 0], ["(-x,y)", 0], [0, "(x,y)"], [0, "(-x,y)"]],
    }
    raises(
        data, InvalidValueError, "row 2 (v2, Lc1); row 3 (v3, Lc1)", "not connected", compile_=False
    )


def test_loop():
    data = {
        "links": ["Lc1", "Lc1", "Lc1"],
        "joints": ["Jv1", "Jv1", "Jv1"],
        "aim": [["(x,y)", "(y,x)", 0], ["(-x,y)", 0, "(y,x)"], [0, "(-y,x)", "(-x,y)"]],
    }
    raises(
        data,
        InvalidValueError,
        "column 3 (e3, Jv1) closes a loop v1 - v0 - v2 - v1",
        "tree",
        compile_=False,
    )


def test_ragged_matrix():
    data = scara()
    data["aim"][3] = data["aim"][3][:-1]
    raises(
        data,
        InvalidValueError,
        "row 3 (v3, Lc1) has 5 entries",
        "needs 6",
        "ragged",
        compile_=False,
    )


def test_other_file_defects(tmp_path):
    data = scara()
    data["aim"].pop()
    raises(data, InvalidValueError, "7 module types", "one row per module", compile_=False)
    data = scara()
    data["link"] = data.pop("links")
    raises(data, InvalidValueError, "unknown keys ['link']", compile_=False)
    raises(
        {
            "modules": {"a": "Lc1"},
            "connections": [{"type": "Jv1", "ports": {"a": "(x,y)", "b": "(-x,y)"}}],
        },
        UnknownNameError,
        "connection 1 (e1)",
        "module 'b' is not in 'modules'",
        compile_=False,
    )
    raises(
        {
            "modules": {"a": "Lc1", "b": "Lc1", "c": "Lc1"},
            "connections": [{"type": "Jv1", "ports": {"a": "(x,y)", "b": "(-x,y)", "c": "(y,x)"}}],
        },
        InvalidValueError,
        "connection 1 (e1) has 3 entries",
        "exactly two modules",
        compile_=False,
    )
    raises(
        {
            "modules": {"a": "Lc1", "b": "Lc1", "b_ee": "Lc1"},
            "connections": [
                {"type": "Jv1", "ports": {"a": "(x,y)", "b": "(-x,y)"}},
                {"type": "Jv1", "ports": {"a": "(y,x)", "b_ee": "(-y,x)"}},
            ],
        },
        InvalidValueError,
        "leaf module 'b'",
        "'b_ee'",
        compile_=False,
    )
    raises(
        {
            "modules": {"a": "Lc1", "e1": "Lc1"},
            "connections": [{"type": "Jv1", "ports": {"a": "(x,y)", "e1": "(-x,y)"}}],
        },
        InvalidValueError,
        "'e1' is used by a module and a joint",
        compile_=False,
    )
    path = tmp_path / "bad.yaml"
    path.write_text("aim: [[(z,x), 0]\n")
    raises(path, InvalidValueError, "bad.yaml", "not valid YAML", compile_=False)
    raises(tmp_path / "missing.yaml", ModcalError, "does not exist", compile_=False)


# -- end to end: a branched robot calibrated from several leaves at once ---------------------------
def test_figure5_calibrated_from_all_leaves_at_once():
    compiled = aim_to_urdf(EXAMPLES / "paper_figure5.yaml")
    model = from_urdf_text(compiled.urdf, frames=compiled.leaf_frames)
    layout = error_layout(model, offsets=False, tool=True)
    assert {b.name for b in layout.blocks if b.kind == "fixed"} == {
        "v1_ee_joint",
        "v6_ee_joint",
        "v7_ee_joint",
    }
    rng = np.random.default_rng(11)
    truth = apply_errors(model, random_errors(layout, rng, error_m=1e-3, error_rad=1e-3))
    data = simulate_measurements(truth, random_configurations(truth, 40, rng), rng)
    assert set(data.frames) == set(compiled.leaf_frames)
    result = identify(Problem(model, data, layout, known_base=True, known_marker=True))
    assert result.convergence.converged
    held_out_values = random_configurations(truth, 60, rng)
    held_out = simulate_measurements(truth, held_out_values, rng)
    before, after = evaluate(model, held_out), evaluate(result.fit.calibrated, held_out)
    assert before.max_position_m > 1e-4
    assert after.max_position_m < 1e-9 and after.max_orientation_rad < 1e-9
    for frame in compiled.leaf_frames:  # every branch on its own
        fitted = result.fit.calibrated.frame_placements(held_out_values, frame)
        true = truth.frame_placements(held_out_values, frame)
        assert np.linalg.norm(fitted[:, :3, 3] - true[:, :3, 3], axis=1).max() < 1e-9


def test_errors_from_a_file_name_the_file(tmp_path):
    data = scara()
    data["joints"][1] = "Jr1"
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InvalidValueError, match=r"robot\.yaml: column 2 \(e2, Jr1\)"):
        aim_to_urdf(path)
    data["aim"][0][0] = "(z,z)"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InvalidValueError, match=r"robot\.yaml: row 0 \(v0\), column 1 \(e1\)"):
        load_assembly(path)


def test_a_key_given_twice_is_an_error_not_the_last_one(tmp_path):
    from modcal_pin.measurements.column_maps import read_column_map

    aim = tmp_path / "dup.yaml"
    aim.write_text("name: dup\nmodules: {a: Lc2, a: Lc1}\nconnections: []\n")
    with pytest.raises(
        InvalidValueError, match=r"dup.yaml.* line 2, column 19: the key 'a' is given twice$"
    ):
        load_assembly(aim)
    columns = tmp_path / "map.yaml"
    columns.write_text("columns:\n  x: X\n  x: Y\n")
    with pytest.raises(InvalidValueError, match=r"the key 'x' is given twice"):
        read_column_map(columns)
