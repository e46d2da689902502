"""The module catalog: templates parse, match the paper's dimensions, can be replaced (that the
wheel ships them is checked by .ci/run: building it reaches the package index)."""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

import modcal_pin
from modcal_pin.assembly.aim_files import load_assembly
from modcal_pin.assembly.catalog import FACES, default_catalog_dir, load_catalog
from modcal_pin.assembly.compiler import aim_to_urdf, compile_assembly
from modcal_pin.exceptions import InvalidValueError, ModcalError

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
MODULES = ("Lr1", "Lr2", "Lc1", "Lc2", "Lp1", "Lp2")
CONNECTORS = tuple(f"J{k}{s}" for k in "rpv" for s in "123")


def test_every_template_parses_and_matches_the_paper_dimensions():
    catalog = load_catalog()
    assert sorted(catalog.modules) == sorted(MODULES) and sorted(catalog.connectors) == sorted(
        CONNECTORS
    )
    for name, module in catalog.modules.items():
        assert module.size == ("large" if name.endswith("1") else "small")
        assert module.faces == FACES
        h = 0.175 if module.size == "large" else 0.1375
        for socket in module.sockets:
            expected = 0.3375 if (name, socket.face) == ("Lp2", "+z") else h
            assert socket.distance == expected, (name, socket)
        actuated = module.actuated_socket
        kind = {"r": "revolute", "p": "prismatic", "c": None}[name[1]]
        assert (actuated.face, actuated.actuated) == ("+z", kind) if kind else actuated is None
        if kind == "revolute":
            assert (module.limits.lower, module.limits.upper) == (-np.pi, np.pi)
        elif kind == "prismatic":
            assert (module.limits.lower, module.limits.upper) == (0.0, 0.2)
        assert module.inertial.mass > 0 and np.all(np.linalg.eigvalsh(module.inertial.inertia) > 0)
        assert module.shapes and {s.kind for s in module.shapes} <= {"box", "cylinder"}
    sizes = {"1": ("large", "large"), "2": ("large", "small"), "3": ("small", "small")}
    for name, connector in catalog.connectors.items():
        assert connector.joint == {"r": "revolute", "p": "prismatic", "v": "fixed"}[name[1]]
        assert connector.joins == sizes[name[2]] and connector.length == 0.0
        assert connector.shapes and connector.inertial.mass > 0


@pytest.mark.parametrize(
    "file", ["paper_example1.yaml", "paper_scara.yaml", "paper_figure5.yaml", "scara_keyed.yaml"]
)
def test_every_socket_the_examples_use_exists(file):
    catalog = load_catalog()
    assembly = load_assembly(EXAMPLES / file)
    for i, row in enumerate(assembly.ports):
        module = catalog.module(assembly.module_types[i])
        assert all(p is None or module.find_socket(p.socket) is not None for p in row)
    for kind in assembly.joint_types:
        catalog.connector(kind)


def test_editable_checkout_finds_the_top_level_templates():
    folder = Path(str(default_catalog_dir()))
    assert (folder / "Lr1.yaml").is_file()
    if (
        Path(modcal_pin.__file__).resolve().parent == ROOT / "modcal_pin"
    ):  # running from the checkout
        assert folder.resolve() == (ROOT / "urdf_templates").resolve()
    assert load_catalog() is load_catalog()  # the packaged catalog is loaded once


# -- user catalogs ---------------------------------------------------------------------------------
def user_catalog(tmp_path: Path) -> Path:
    folder = tmp_path / "catalog"
    shutil.copytree(Path(str(default_catalog_dir())), folder)
    (folder / "Lt2.yaml").write_text(
        textwrap.dedent("""\
        kind: module
        description: "a small tube: sockets only at its two ends"
        size: small
        sockets:
          "+z": {distance: 0.25}
          "-z": {distance: 0.25}
        inertial: {mass: 1.0, inertia: {ixx: 0.02, iyy: 0.02, izz: 0.002}}
        geometry:
          - {shape: cylinder, radius: 0.06, length: 0.5}
        """)
    )
    return folder


def test_a_user_catalog_adds_a_module_type(tmp_path):
    folder = user_catalog(tmp_path)
    aim = {
        "name": "tube",
        "links": ["Lr2", "Lt2"],
        "joints": ["Jr3"],
        "aim": [["(z,x)"], ["(-z,x)"]],
    }
    path = tmp_path / "tube.yaml"
    import yaml

    path.write_text(yaml.safe_dump(aim))
    compiled = aim_to_urdf(path, catalog_dir=folder)
    np.testing.assert_array_equal(compiled.dyads[0].T0[:3, 3], [0, 0, 0.1375 + 0.25])
    assert compiled.catalog_folder == str(folder)
    with pytest.raises(ModcalError, match="unknown module type 'Lt2'"):
        aim_to_urdf(path)  # not in the packaged catalog


def test_a_socket_the_module_does_not_have(tmp_path):
    catalog = load_catalog(user_catalog(tmp_path))
    assembly = load_assembly(
        {"links": ["Lr2", "Lt2"], "joints": ["Jr3"], "aim": [["(z,x)"], ["(x,y)"]]}
    )
    with pytest.raises(
        InvalidValueError,
        match=r"row 1 \(v1, Lt2\), column 1 \(e1, Jr3\): module type Lt2 has no "
        r"socket \+x; its sockets: \+z, -z",
    ):
        compile_assembly(assembly, catalog)


BAD_TEMPLATES = {
    "unknown kind": ("kind: part\n", "kind 'part'"),
    "bad face": (
        'kind: module\nsize: large\nsockets: {"+w": {distance: 0.1}}\n',
        "socket face '+w'",
    ),
    "bad size": ('kind: module\nsize: huge\nsockets: {"+z": {distance: 0.1}}\n', "size 'huge'"),
    "two actuated": (
        'kind: module\nsize: large\nsockets: {"+z": {distance: 0.1, actuated: revolute}, '
        '"-z": {distance: 0.1, actuated: prismatic}}\njoint: {lower: -1, upper: 1}\n'
        "inertial: {mass: 1, inertia: {ixx: 1, iyy: 1, izz: 1}}\n",
        "at most one actuated",
    ),
    "no limits": (
        'kind: module\nsize: large\nsockets: {"+z": {distance: 0.1, actuated: revolute}}\n'
        "inertial: {mass: 1, inertia: {ixx: 1, iyy: 1, izz: 1}}\n",
        "needs 'joint",
    ),
    "bad inertia": (
        'kind: module\nsize: large\nsockets: {"+z": {distance: 0.1}}\n'
        "inertial: {mass: 1, inertia: {ixx: 1, iyy: 1, izz: 5}}\n",
        "not physical",
    ),
    "negative distance": (
        'kind: module\nsize: large\nsockets: {"+z": {distance: -0.1}}\n',
        "must be >= 0",
    ),
    "bad connector": ("kind: connector\njoint: revolute\njoins: [large]\n", "joins ['large']"),
    "bad shape": (
        "kind: connector\njoint: fixed\njoins: [large, large]\ngeometry: [{shape: cone}]\n",
        "shape 'cone'",
    ),
    "typo": (
        "kind: connector\njoint: fixed\njoins: [large, large]\nlenght: 0.1\n",
        "unknown keys ['lenght']",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_TEMPLATES))
def test_bad_templates_name_the_file_and_the_field(tmp_path, case):
    folder = user_catalog(tmp_path)
    text, fragment = BAD_TEMPLATES[case]
    (folder / "Xx1.yaml").write_text(text)
    with pytest.raises(InvalidValueError) as info:
        load_catalog(folder)
    assert "Xx1.yaml" in str(info.value) and fragment in str(info.value), str(info.value)


def test_catalog_folder_errors(tmp_path):
    with pytest.raises(ModcalError, match="does not exist"):
        load_catalog(tmp_path / "nowhere")
    with pytest.raises(InvalidValueError, match="0 module and 0 connector templates"):
        load_catalog(tmp_path)
    folder = user_catalog(tmp_path)
    (folder / "Lc1.yaml").write_text((folder / "Lc1.yaml").read_text() + "name: Lc9\n")
    with pytest.raises(InvalidValueError, match="differs from the file name"):
        load_catalog(folder)
