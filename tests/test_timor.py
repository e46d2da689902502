"""Timor module sets as catalogs and Timor assemblies compiled to URDF.

The shipped sets are read from the installed timor-python wheel (located through
importlib.metadata; ``timor`` is never imported: it needs Pinocchio 2 and the network). Every
compiled model is compared with an independent composition written here from the raw JSON: the
chain of connector poses, mated connectors facing each other (Rx(pi)) and joints moving about or
along z of their frames (benchmarks/bench_vs_timor.py compares with Timor's own models).
"""

import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from modcal_pin.assembly.compiler import aim_to_urdf
from modcal_pin.assembly.timor_files import load_timor_assembly, sample_set
from modcal_pin.assembly.timor_set import load_module_set
from modcal_pin.exceptions import ModcalError
from modcal_pin.testing import assert_se3_close

ANGLED = Path(__file__).parent / "data" / "timor" / "angled" / "modules.json"
EXAMPLES = Path(__file__).parent.parent / "examples" / "timor"
RX_PI = np.diag([1.0, -1.0, -1.0, 1.0])
IMPROV_ARM = {
    "moduleSet": "IMPROV",
    "moduleOrder": ["1", "21", "4", "22", "5", "23", "12"],
    "moduleConnection": [
        [0, "base_out", 1, "21_proximal_connector"],
        [1, "21_distal_connector", 2, "4_proximal_connector"],
        [2, "4_distal_connector", 3, "22_proximal_connector"],
        [3, "22_distal_connector", 4, "5_proximal_connector"],
        [4, "5_distal_connector", 5, "23_proximal_connector"],
        [5, "23_distal_connector", 6, "12_proximal_connector"],
    ],
    "baseConnection": [[0, "base", 0]],
    "basePose": [[[0, -1, 0, 0.4], [1, 0, 0, -0.1], [0, 0, 1, 0.75], [0, 0, 0, 1]]],
}
# 4 revolute joints and 1 prismatic between links of the primitive set
PRIMITIVE_ARM = json.loads((EXAMPLES / "primitive_arm.json").read_text())
ANGLED_FORWARD = {  # the two-joint module twice (RP, RP-1); connectors at odd angles
    "moduleSet": "angled",
    "moduleOrder": ["base", "RP", "link", "RP", "tool"],
    "moduleConnection": [
        [0, "out", 1, "RP_in"],
        [1, "RP_out", 2, "link_in"],
        [2, "link_out", 3, "RP_in"],
        [3, "RP_out", 4, "tool_in"],
    ],
    "baseConnection": [[0, "base", 0]],
    "basePose": [[[0, -1, 0, 0.5], [1, 0, 0, -0.2], [0, 0, 1, 0.1], [0, 0, 0, 1]]],
}
ANGLED_REVERSED = {  # RP fastened by its distal connector: the walk crosses its joints backwards
    "moduleSet": "angled",
    "moduleOrder": ["base", "RP", "link", "tool"],
    "moduleConnection": [
        [0, "out", 1, "RP_out"],
        [1, "RP_in", 2, "link_in"],
        [2, "link_out", 3, "tool_in"],
    ],
}


def shipped(name: str) -> Path:
    try:
        importlib.metadata.distribution("timor-python")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("timor-python is not installed (.ci/run installs it with --no-deps)")
    return sample_set(name)


# -- the independent composition ------------------------------------------------------------------
def _modules(set_file: Path) -> dict:
    return {m["header"]["ID"]: m for m in json.loads(set_file.read_text())["modules"]}


def _pose(value) -> np.ndarray:
    return np.asarray(value, dtype=float) if value is not None else np.eye(4)


def _motion(kind: str, q: float) -> np.ndarray:
    T = np.eye(4)
    if kind == "revolute":
        T[:2, :2] = [[np.cos(q), -np.sin(q)], [np.sin(q), np.cos(q)]]
    else:
        T[2, 3] = q
    return T


def _through_module(module: dict, entry: str, exit_: str | None, qs: list) -> np.ndarray:
    """T from connector ``entry`` to connector ``exit_`` (or the module's other connector), taking
    joint values from ``qs`` in the order the path crosses the joints."""
    owner = {c["ID"]: b for b in module["bodies"] for c in b["connectors"]}
    if exit_ is None:
        exit_ = next(c for c in owner if c != entry)
    T = np.linalg.inv(
        _pose(next(c for c in owner[entry]["connectors"] if c["ID"] == entry)["pose"])
    )
    body, target = owner[entry]["ID"], owner[exit_]["ID"]
    while body != target:  # the bodies of the shipped and test modules form a chain
        for joint in module.get("joints", []):
            P, C = _pose(joint.get("poseParent")), _pose(joint.get("poseChild"))
            if joint["parent"] == body and _leads(module, joint["child"], target, joint):
                T = T @ P @ _motion(joint["type"], qs.pop(0)) @ C
                body = joint["child"]
                break
            if joint["child"] == body and _leads(module, joint["parent"], target, joint):
                T = T @ np.linalg.inv(C) @ _motion(joint["type"], qs.pop(0)) @ np.linalg.inv(P)
                body = joint["parent"]
                break
    return T @ _pose(next(c for c in owner[exit_]["connectors"] if c["ID"] == exit_)["pose"])


def _leads(module: dict, body: str, target: str, used: dict) -> bool:
    if body == target:
        return True
    for joint in module.get("joints", []):
        if joint is not used and body in (joint["parent"], joint["child"]):
            other = joint["child"] if joint["parent"] == body else joint["parent"]
            return _leads(module, other, target, joint)
    return False


def composed_tool_pose(set_file: Path, assembly: dict, q: np.ndarray) -> np.ndarray:
    """The free end connector's world pose of a serial assembly (modules fastened in order)."""
    modules, qs = _modules(set_file), list(q)
    base_pose = assembly.get("basePose", [np.eye(4).tolist()])[0]
    T = _pose(base_pose) @ RX_PI
    entry = assembly.get("baseConnection", [[0, "base"]])[0][1]
    order, links = assembly["moduleOrder"], assembly["moduleConnection"]
    for k, module_id in enumerate(order):
        exit_ = links[k][1] if k < len(links) else None
        T = T @ _through_module(modules[module_id], entry, exit_, qs)
        if k < len(links):
            T, entry = T @ RX_PI, links[k][3]
    assert not qs
    return T


def check_against_composition(set_file: Path, assembly: dict, tmp_path: Path, catalog=None):
    path = tmp_path / "assembly.json"
    path.write_text(json.dumps(assembly))
    compiled = aim_to_urdf(path, catalog)
    model = pin.buildModelFromXML(compiled.urdf)
    data = model.createData()
    tool = model.getFrameId(compiled.tool_frame)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        pin.framesForwardKinematics(model, data, q)
        expected = composed_tool_pose(set_file, assembly, q)
        assert_se3_close(data.oMf[tool].homogeneous, expected, 1e-12, 1e-12)
    return compiled, model


# -- the shipped sets -----------------------------------------------------------------------------
def test_the_shipped_sets_are_read_with_their_two_joint_modules():
    improv = load_module_set(shipped("IMPROV"))
    assert improv.name == "IMPROV" and len(improv.modules) == 16
    two_joints = sorted(m.id for m in improv.modules.values() if len(m.joints) == 2)
    assert two_joints == ["21", "22", "23", "29"]
    body, connector = improv.modules["13"].connector("13_distal_connector")
    assert (connector.gender, connector.type, connector.size) == ("m", "eef", (3.0,))
    assert any(
        s.kind == "mesh" and Path(s.mesh).is_file() for s in improv.modules["12"].bodies[0].visuals
    )
    primitives = load_module_set(shipped("geometric_primitive_modules"))
    assert {j.type for m in primitives.modules.values() for j in m.joints} == {
        "revolute",
        "prismatic",
    }


def test_an_improv_arm_equals_its_composition_with_timor_names(tmp_path):
    compiled, model = check_against_composition(shipped("IMPROV"), IMPROV_ARM, tmp_path)
    names = [f"{m}.{m}_joint_{k}" for m in ("21", "22", "23") for k in (1, 2)]
    assert list(model.names)[1:] == names == list(compiled.movable_joints)
    assert compiled.tool_frame == "12.12.12_distal_connector"
    masses = sum(b.inertial.mass for m in compiled.assembly.modules for b in m.bodies if b.inertial)
    assert sum(i.mass for i in model.inertias) == pytest.approx(masses, abs=1e-12)


def test_a_primitive_arm_with_a_prismatic_joint_equals_its_composition(tmp_path):
    compiled, model = check_against_composition(
        shipped("geometric_primitive_modules"), PRIMITIVE_ARM, tmp_path
    )
    assert [j.shortname() for j in model.joints[1:]] == ["JointModelRZ"] * 3 + [
        "JointModelPZ",
        "JointModelRZ",
    ]
    assert compiled.movable_joints[3] == "J1.Prismatic"
    assert compiled.tool_frame == "eef.EEF.end-effector"


def test_without_connections_the_modules_form_a_chain_in_order(tmp_path):
    serial = {
        k: v for k, v in IMPROV_ARM.items() if k not in ("moduleConnection", "baseConnection")
    }
    a, b = (tmp_path / "a.json", tmp_path / "b.json")
    a.write_text(json.dumps(serial))
    b.write_text(json.dumps(IMPROV_ARM))
    shipped("IMPROV")
    assert aim_to_urdf(a).urdf.replace("'a'", "'b'").replace('"a"', '"b"') == aim_to_urdf(b).urdf


# -- connectors at any pose, joints crossed either way, repeated modules ---------------------------
def test_connectors_at_any_angle_and_two_joint_modules(tmp_path):
    compiled, _ = check_against_composition(ANGLED, ANGLED_FORWARD, tmp_path, ANGLED)
    assert compiled.movable_joints == ("RP.RP_rev", "RP.RP_pri", "RP-1.RP_rev", "RP-1.RP_pri")
    assert compiled.tool_frame == "tool.tool.tcp"


def test_a_module_fastened_backwards_is_crossed_from_its_child(tmp_path):
    compiled, _ = check_against_composition(ANGLED, ANGLED_REVERSED, tmp_path, ANGLED.parent)
    assert compiled.movable_joints == ("RP.RP_pri", "RP.RP_rev")


def test_the_keyed_form_names_instances_and_connectors(tmp_path):
    keyed = {
        "name": "bent",
        "moduleSet": "angled",
        "modules": {"foot": "base", "wrist": "RP", "arm": "link", "hand": "tool"},
        "connections": [
            ["foot", "out", "wrist", "RP_out"],
            ["wrist", "RP_in", "arm", "link_in"],
            ["arm", "link_out", "hand", "tool_in"],
        ],
    }
    path = tmp_path / "bent.yaml"
    path.write_text(json.dumps(keyed))
    ours = aim_to_urdf(path, ANGLED)
    (tmp_path / "timor.json").write_text(json.dumps(ANGLED_REVERSED))
    timor = aim_to_urdf(tmp_path / "timor.json", ANGLED)
    assert ours.movable_joints == ("wrist.RP_pri", "wrist.RP_rev")
    a, b = (pin.buildModelFromXML(c.urdf) for c in (ours, timor))
    for i in range(1, a.njoints):
        assert_se3_close(a.jointPlacements[i].homogeneous, b.jointPlacements[i].homogeneous, 0, 0)


# -- bad input ------------------------------------------------------------------------------------
def _bad(change) -> dict:
    assembly = json.loads(json.dumps(ANGLED_FORWARD))
    change(assembly)
    return assembly


BAD = [
    (lambda a: a["moduleOrder"].__setitem__(2, "elbow"), ["moduleOrder[2]", "'elbow'", "link"]),
    (
        lambda a: a["moduleConnection"][1].__setitem__(1, "RP_in"),
        ["connector 'RP_in'", "module 1 (RP)", "used twice"],
    ),
    (
        lambda a: a["moduleConnection"][3].__setitem__(3, "tcp"),
        [
            "module 3 (RP-1) connector 'RP_out'",
            "module 4 (tool) connector 'tcp'",
            "genders h and m",
            "types 'flange' and 'eef'",
            "sizes [0.06] and []",
        ],
    ),
    (lambda a: a["moduleConnection"][0].__setitem__(3, "RP_top"), ["module 1 (RP)", "'RP_top'"]),
    (lambda a: a["moduleConnection"][2].__setitem__(2, 9), ["module index 9", "0 to 4"]),
    (lambda a: a["moduleConnection"].append([4, "tcp", 0, "base"]), ["'base'", "used twice"]),
]


@pytest.mark.parametrize("change, words", BAD)
def test_bad_assemblies_are_named_in_one_line_and_nothing_is_written(tmp_path, change, words):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(_bad(change)))
    with pytest.raises(ModcalError) as raised:
        load_timor_assembly(path, ANGLED)
    for word in words:
        assert word in str(raised.value)
    out = tmp_path / "out.urdf"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "modcal_pin.cli",
            "aim2urdf",
            str(path),
            "-o",
            str(out),
            "--catalog",
            str(ANGLED),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 1 and len(done.stderr.strip().splitlines()) == 1
    assert str(path) in done.stderr and not out.exists()


def test_every_incompatible_connection_is_named():
    def both(a):
        a["moduleConnection"][3][3] = "tcp"
        a["moduleConnection"][0][1] = "base"
        a["baseConnection"] = [[0, "out", 0]]

    with pytest.raises(ModcalError, match="2 incompatible connection") as raised:
        load_timor_assembly(_bad(both), ANGLED)
    assert "connection 0" in str(raised.value) and "connection 3" in str(raised.value)


MASSLESS = {"mass": 0, "r_com": [0, 0, 0], "inertia": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]}
IDENTITY = np.eye(4).tolist()


def _one_module(body: dict, joints: list | None = None) -> str:
    module = {"header": {"ID": "x"}, "bodies": [body], "joints": joints or []}
    return json.dumps({"modules": [module]})


@pytest.mark.parametrize(
    "content, words",
    [
        ('{"modules": {"a": 1}}', ["not a Timor module set"]),
        (_one_module({"ID": "b", "mass": 1}), ["module 'x'", "body 'b'", "r_com"]),
        (
            _one_module({"ID": "b", "connectors": [{"ID": "c", "gender": "x"}], **MASSLESS}),
            ["module 'x'", "connector 'c'", "gender 'x'"],
        ),
        (
            _one_module(
                {
                    "ID": "b",
                    "connectors": [{"ID": "c", "pose": np.diag([1, 2, 1, 1]).tolist()}],
                    **MASSLESS,
                }
            ),
            ["connector 'c'", "not a rigid transform"],
        ),
        (
            _one_module(
                {"ID": "b", **MASSLESS},
                [
                    {
                        "ID": "j",
                        "type": "revolute",
                        "parent": "b",
                        "child": "z",
                        "poseParent": IDENTITY,
                    }
                ],
            ),
            ["joint 'j'", "child body 'z'"],
        ),
    ],
)
def test_a_set_that_is_not_timor_s_schema_is_named(tmp_path, content, words):
    path = tmp_path / "modules.json"
    path.write_text(content)
    with pytest.raises(ModcalError) as raised:
        load_module_set(path)
    for word in words + [str(path)]:
        assert word in str(raised.value)


def test_the_examples_compile_and_the_set_is_never_overwritten(tmp_path):
    shipped("IMPROV")
    examples = Path(__file__).parent.parent / "examples" / "timor"
    keyed = aim_to_urdf(examples / "improv_arm_keyed.yaml")
    timor = aim_to_urdf(examples / "improv_arm.json")
    assert keyed.movable_joints == tuple(
        f"{m}.{n}_joint_{k}"
        for m, n in (("shoulder", 21), ("elbow", 22), ("wrist", 23))
        for k in (1, 2)
    )
    assert len(timor.movable_joints) == 6 and keyed.tool_frame == "hand.12.12_distal_connector"
    assert len(aim_to_urdf(examples / "primitive_arm.json").movable_joints) == 5
    copy = tmp_path / "modules.json"
    copy.write_bytes(ANGLED.read_bytes())
    (tmp_path / "a.json").write_text(json.dumps(ANGLED_FORWARD))
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "modcal_pin.cli",
            "aim2urdf",
            str(tmp_path / "a.json"),
            "-o",
            str(copy),
            "--catalog",
            str(copy),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 1 and "also an input" in done.stderr
    assert copy.read_bytes() == ANGLED.read_bytes()


def test_a_tree_has_a_frame_per_free_end_each_moved_by_its_own_branch(tmp_path):
    tree = {
        "moduleSet": "angled",
        "moduleOrder": ["base", "RP", "tee", "RP", "tool", "link", "tool"],
        "moduleConnection": [
            [0, "out", 1, "RP_in"],
            [1, "RP_out", 2, "tee_in"],
            [2, "tee_left", 3, "RP_in"],
            [3, "RP_out", 4, "tool_in"],
            [2, "tee_right", 5, "link_in"],
            [5, "link_out", 6, "tool_in"],
        ],
    }
    path = tmp_path / "tree.json"
    path.write_text(json.dumps(tree))
    compiled = aim_to_urdf(path, ANGLED)
    assert compiled.leaf_frames == ("tool-1.tool.tcp", "tool.tool.tcp")
    model = pin.buildModelFromXML(compiled.urdf)
    data = model.createData()
    left = {  # each branch alone, as a chain the composition can follow
        "moduleOrder": ["base", "RP", "tee", "RP", "tool"],
        "moduleConnection": tree["moduleConnection"][:4],
    }
    right = {
        "moduleOrder": ["base", "RP", "tee", "link", "tool"],
        "moduleConnection": tree["moduleConnection"][:2]
        + [[2, "tee_right", 3, "link_in"], [3, "link_out", 4, "tool_in"]],
    }
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        pin.framesForwardKinematics(model, data, q)
        values = dict(zip(list(model.names)[1:], q))
        for chain, frame, joints in (
            (left, "tool.tool.tcp", ["RP.RP_rev", "RP.RP_pri", "RP-1.RP_rev", "RP-1.RP_pri"]),
            (right, "tool-1.tool.tcp", ["RP.RP_rev", "RP.RP_pri"]),
        ):
            expected = composed_tool_pose(ANGLED, chain, np.array([values[j] for j in joints]))
            assert_se3_close(data.oMf[model.getFrameId(frame)].homogeneous, expected, 1e-12, 1e-12)
