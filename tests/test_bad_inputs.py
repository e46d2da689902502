"""The bad-input corpus: AIM files, catalog templates, URDFs, measurement CSVs, column maps,
reports, command-line options and API arguments, each wrong in one way.

Every case must give a ModcalError whose message names the file (where there is one), the row,
column, element or value at fault, and what is allowed. On the command line every case exits 1
with exactly that one line on stderr: no traceback, no C++ output, and the flag's own name.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import perturbed

from modcal_pin.assembly.aim_files import load_assembly
from modcal_pin.assembly.catalog import default_catalog_dir, load_catalog
from modcal_pin.assembly.compiler import aim_to_urdf
from modcal_pin.cli import main
from modcal_pin.engine.error_geometry import ErrorParameters
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, identify
from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.measurements.column_maps import read_column_map
from modcal_pin.measurements.consistency import check_measurements
from modcal_pin.measurements.measurement_files import CsvOptions, csv_text, read_csv
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import simulate_measurements
from modcal_pin.robot.loading import from_urdf_file, load_model

ROOT = Path(__file__).resolve().parent.parent
SCARA = (ROOT / "examples" / "paper_scara.yaml").read_text()
KEYED = (ROOT / "examples" / "scara_keyed.yaml").read_text()
JOINTS = (
    "shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint"
)
ROBOT = """<robot name="r"><link name="a"/><link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """Valid inputs to corrupt: UR10 pose data (40 rows) and held-out data (20), position data."""
    folder = tmp_path_factory.mktemp("good")
    model = load_model("ur10", ["tool0"])
    truth, _ = perturbed(model, seed=5)
    rng = np.random.default_rng(5)
    for name, n, measure in (
        ("data.csv", 40, "pose"),
        ("valid.csv", 20, "pose"),
        ("points.csv", 40, "position"),
    ):
        data = simulate_measurements(
            truth, random_configurations(model, n, rng), rng, measure, 5e-5, 1e-4
        )
        (folder / name).write_text(csv_text(data))
    return folder


def lines_of(good, name="data.csv") -> list[list[str]]:
    return [line.split(",") for line in (good / name).read_text().splitlines()]


def write_rows(path: Path, rows) -> Path:
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    return path


def edited(good, tmp, change, name="data.csv") -> Path:
    """The good CSV with ``change(rows)`` applied (rows[0] is the header), as tmp/bad.csv."""
    rows = lines_of(good, name)
    change(rows)
    return write_rows(tmp / "bad.csv", rows)


def set_cell(rows, row: int, column: str, value: str) -> None:
    rows[row][rows[0].index(column)] = value


def scaled_positions(factor: float):
    def change(rows):
        for r in rows[1:]:
            for c in ("x", "y", "z"):
                k = rows[0].index(c)
                r[k] = repr(float(r[k]) * factor)

    return change


def catalog_with(tmp, name: str, text: str | bytes | None) -> Path:
    """A copy of the packaged catalog with template ``name`` replaced (None: removed)."""
    folder = tmp / "catalog"
    shutil.copytree(default_catalog_dir(), folder)
    target = folder / name
    if text is None:
        target.unlink()
    elif isinstance(text, bytes):
        target.write_bytes(text)
    else:
        target.write_text(text)
    return folder


def lr1(tmp, old: str, new: str) -> Path:
    text = (default_catalog_dir() / "Lr1.yaml").read_text()
    assert old in text
    return catalog_with(tmp, "Lr1.yaml", text.replace(old, new, 1))


def file(tmp, name: str, content: str | bytes) -> Path:
    path = tmp / name
    path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    return path


def urdf(tmp, text: str | bytes) -> Path:
    return file(tmp, "bad.urdf", text)


def robot_with(old: str, new: str) -> str:
    assert old in ROBOT
    return ROBOT.replace(old, new, 1)


# -- library cases: name -> (action(tmp, good), message fragments) ---------------------------------
API = {
    # AIM files
    "aim: not YAML": (
        lambda t, g: load_assembly(file(t, "bad.yaml", "links: [Lr1, Lc1\naim: 0\n")),
        ["bad.yaml", "not valid YAML", "line"],
    ),
    "aim: not JSON": (
        lambda t, g: load_assembly(file(t, "bad.json", '{"links": ["Lr1",]')),
        ["bad.json", "not valid JSON", "line 1"],
    ),
    "aim: empty YAML file": (
        lambda t, g: load_assembly(file(t, "bad.yaml", b"")),
        ["bad.yaml", "must hold a mapping", "'aim'", "'modules'"],
    ),
    "aim: empty JSON file": (
        lambda t, g: load_assembly(file(t, "bad.json", b"")),
        ["bad.json", "not valid JSON"],
    ),
    "aim: a list, not a mapping": (
        lambda t, g: load_assembly(file(t, "bad.yaml", "- Lr1\n- Lc1\n")),
        ["bad.yaml", "must hold a mapping"],
    ),
    "aim: not UTF-8": (
        lambda t, g: load_assembly(file(t, "bad.yaml", b"name: \xff\xfe\n")),
        ["bad.yaml", "cannot read AIM file"],
    ),
    "aim: missing file": (
        lambda t, g: load_assembly(t / "missing.yaml"),
        ["missing.yaml", "does not exist"],
    ),
    "aim: duplicate module key": (
        lambda t, g: load_assembly(
            file(t, "bad.yaml", KEYED.replace("  column: Lc1", "  base: Lc1"))
        ),
        ["bad.yaml", "'base' is given twice", "line"],
    ),
    "aim: 'prots' typo": (
        lambda t, g: load_assembly(
            file(t, "bad.yaml", KEYED.replace("type: Jr1, ports:", "type: Jr1, prots:"))
        ),
        [
            "bad.yaml",
            "connection 1",
            "unknown keys ['prots']",
            "allowed: ['name', 'ports', 'serial', 'type']",
        ],
    ),
    "aim: unknown top-level key": (
        lambda t, g: load_assembly(file(t, "bad.yaml", SCARA.replace("links:", "linkz:"))),
        ["bad.yaml", "linkz", "allowed"],
    ),
    "aim: port not perpendicular": (
        lambda t, g: load_assembly(file(t, "bad.yaml", SCARA.replace('"(z,-y)"', '"(z,-z)"', 1))),
        ["bad.yaml", "row 0 (v0), column 1 (e1)", "'(z,-z)'", "not perpendicular", "x, -x, y"],
    ),
    "aim: port malformed": (
        lambda t, g: load_assembly(file(t, "bad.yaml", SCARA.replace('"(z,-y)"', '"(q,x)"', 1))),
        ["bad.yaml", "'(q,x)'", "malformed", "'(a,b)'"],
    ),
    "aim: ragged row": (
        lambda t, g: load_assembly(file(t, "bad.yaml", SCARA.replace("0,        0]", "0]", 1))),
        ["bad.yaml", "row 0", "5 entries", "needs 6"],
    ),
    "aim: one port in a connection": (
        lambda t, g: load_assembly(
            file(t, "bad.yaml", KEYED.replace(', column: "(-x,y)"}}', "}}"))
        ),
        ["bad.yaml", "connection 1 (j1)", "has 1 entry in 'ports'", "exactly two"],
    ),
    "aim: connection to an unknown module": (
        lambda t, g: load_assembly(
            file(t, "bad.yaml", KEYED.replace('column: "(-x,y)"}}', 'colum: "(-x,y)"}}'))
        ),
        ["bad.yaml", "module 'colum' is not in 'modules'", "column"],
    ),
    "aim: unknown module type": (
        lambda t, g: aim_to_urdf(file(t, "bad.yaml", KEYED.replace("Lc1 ", "Lx9 ", 1))),
        ["bad.yaml", "'Lx9'", "Lc1, Lc2"],
    ),
    "aim: unknown connector type": (
        lambda t, g: aim_to_urdf(file(t, "bad.yaml", KEYED.replace("type: Jr1", "type: Jq1", 1))),
        ["bad.yaml", "'Jq1'", "Jp1"],
    ),
    "aim: joint type not a string": (
        lambda t, g: load_assembly(file(t, "bad.yaml", KEYED.replace("type: Jr1", "type: 7", 1))),
        ["bad.yaml", "connection 1 (j1)", "7", "catalog name"],
    ),
    # catalog templates
    "catalog: template not YAML": (
        lambda t, g: load_catalog(catalog_with(t, "Lr1.yaml", "kind: [module\n")),
        ["Lr1.yaml", "not valid YAML", "line"],
    ),
    "catalog: empty template": (
        lambda t, g: load_catalog(catalog_with(t, "Lr1.yaml", b"")),
        ["Lr1.yaml", "expected a mapping", "kind: module"],
    ),
    "catalog: duplicate key": (
        lambda t, g: load_catalog(lr1(t, "size: large", "size: large\nsize: small")),
        ["Lr1.yaml", "'size' is given twice", "line"],
    ),
    "catalog: unknown key": (
        lambda t, g: load_catalog(lr1(t, "size: large", "size: large\nsocket: 1")),
        ["Lr1.yaml", "unknown keys ['socket']", "allowed"],
    ),
    "catalog: unknown size": (
        lambda t, g: load_catalog(lr1(t, "size: large", "size: huge")),
        ["Lr1.yaml", "size 'huge'", "large, small"],
    ),
    "catalog: negative distance": (
        lambda t, g: load_catalog(lr1(t, '"+x": {distance: 0.175}', '"+x": {distance: -1}')),
        ["Lr1.yaml", "socket +x distance = -1", ">= 0"],
    ),
    "catalog: string distance": (
        lambda t, g: load_catalog(lr1(t, '"+x": {distance: 0.175}', '"+x": {distance: abc}')),
        ["Lr1.yaml", "distance = 'abc'", "finite number"],
    ),
    "catalog: NaN distance": (
        lambda t, g: load_catalog(lr1(t, '"+x": {distance: 0.175}', '"+x": {distance: .nan}')),
        ["Lr1.yaml", "distance = nan", "finite number"],
    ),
    "catalog: unknown face": (
        lambda t, g: load_catalog(lr1(t, '"+x": {distance', '"+w": {distance')),
        ["Lr1.yaml", "face '+w'", "+x, -x"],
    ),
    "catalog: unknown kind": (
        lambda t, g: load_catalog(lr1(t, "kind: module", "kind: modul")),
        ["Lr1.yaml", "kind 'modul'", "module, connector"],
    ),
    "catalog: name differs from the file": (
        lambda t, g: load_catalog(lr1(t, "kind: module", "kind: module\nname: Lr9")),
        ["Lr1.yaml", "'Lr9'", "named after its file"],
    ),
    "catalog: no connectors": (
        lambda t, g: load_catalog(_only_modules(t)),
        ["0 connector templates", "at least one of each"],
    ),
    "catalog: missing folder": (
        lambda t, g: load_catalog(t / "nowhere"),
        ["nowhere", "does not exist"],
    ),
    # URDF files
    "urdf: not XML": (
        lambda t, g: from_urdf_file(urdf(t, "this is not a robot"), ["b"]),
        ["bad.urdf", "not valid XML", "line 1"],
    ),
    "urdf: empty file": (
        lambda t, g: from_urdf_file(urdf(t, b""), ["b"]),
        ["bad.urdf", "not valid XML", "empty"],
    ),
    "urdf: not UTF-8": (
        lambda t, g: from_urdf_file(urdf(t, b"<robot \xff/>"), ["b"]),
        ["bad.urdf", "cannot read"],
    ),
    "urdf: wrong root element": (
        lambda t, g: from_urdf_file(urdf(t, "<robots/>"), ["b"]),
        ["bad.urdf", "<robots>", "expected <robot>"],
    ),
    "urdf: zero axis": (
        lambda t, g: from_urdf_file(urdf(t, robot_with('xyz="0 0 1"', 'xyz="0 0 0"')), ["b"]),
        ["bad.urdf", "joint 'j'", "'0 0 0'", "nonzero length"],
    ),
    "urdf: NaN axis": (
        lambda t, g: from_urdf_file(urdf(t, robot_with('xyz="0 0 1"', 'xyz="nan 0 1"')), ["b"]),
        ["bad.urdf", "'nan 0 1'", "finite numbers"],
    ),
    "urdf: two parents": (
        lambda t, g: from_urdf_file(
            urdf(
                t,
                robot_with(
                    "</robot>",
                    (
                        '<link name="c"/><joint name="k" type="fixed">'
                        '<parent link="c"/><child link="b"/></joint></robot>'
                    ),
                ),
            ),
            ["b"],
        ),
        ["bad.urdf", "link 'b' is the child of two joints, 'j' and 'k'"],
    ),
    "urdf: unknown parent link": (
        lambda t, g: from_urdf_file(
            urdf(t, robot_with('parent link="a"', 'parent link="nope"')), ["b"]
        ),
        ["bad.urdf", "joint 'j'", "parent link 'nope'", "not defined"],
    ),
    "urdf: unknown joint type": (
        lambda t, g: from_urdf_file(urdf(t, robot_with('type="revolute"', 'type="twisty"')), ["b"]),
        ["bad.urdf", "'twisty'", "revolute, continuous"],
    ),
    "urdf: origin not numbers": (
        lambda t, g: from_urdf_file(urdf(t, robot_with('xyz="0 0 0.1"', 'xyz="a b c"')), ["b"]),
        ["bad.urdf", "joint name='j'", "'a b c'"],
    ),
    "urdf: no limit on a revolute joint": (
        lambda t, g: from_urdf_file(
            urdf(t, robot_with('<limit lower="-1" upper="1" effort="1" velocity="1"/>', "")), ["b"]
        ),
        ["bad.urdf", "joint 'j'", "no <limit>"],
    ),
    "urdf: limit not a number": (
        lambda t, g: from_urdf_file(urdf(t, robot_with('lower="-1"', 'lower="x"')), ["b"]),
        ["bad.urdf", "joint 'j'", "lower='x'", "finite numbers"],
    ),
    "urdf: duplicate joint name": (
        lambda t, g: from_urdf_file(
            urdf(
                t,
                robot_with(
                    "</robot>",
                    (
                        '<link name="c"/><joint name="j" type="fixed">'
                        '<parent link="b"/><child link="c"/></joint></robot>'
                    ),
                ),
            ),
            ["b"],
        ),
        ["bad.urdf", "joint 'j' twice", "unique"],
    ),
    "urdf: two root links": (
        lambda t, g: from_urdf_file(
            urdf(t, robot_with("</robot>", '<link name="c"/></robot>')), ["b"]
        ),
        ["bad.urdf", "2 root links (a, c)", "one tree"],
    ),
    "urdf: unknown frame": (
        lambda t, g: from_urdf_file(urdf(t, ROBOT), ["bb"]),
        ["unknown frame 'bb'", "bad.urdf", "frames of this model: a, j, b"],
    ),
    "urdf: unknown frame of a big robot": (
        lambda t, g: load_model("ur10", ["tool9"]),
        ["unknown frame 'tool9'", "did you mean 'tool0'", "modcal frames ROBOT"],
    ),
    # measurement CSVs
    "csv: empty file": (
        lambda t, g: read_csv(file(t, "bad.csv", b"")),
        ["bad.csv", "empty", "header row"],
    ),
    "csv: header only": (
        lambda t, g: read_csv(file(t, "bad.csv", "x,y,z\n")),
        ["bad.csv", "header but no data rows"],
    ),
    "csv: missing column": (
        lambda t, g: read_csv(
            edited(g, t, lambda r: [row.pop(r[0].index("z")) for row in r[::-1]])
        ),
        ["bad.csv", "lacks column(s) ['z']"],
    ),
    "csv: duplicated column": (
        lambda t, g: read_csv(edited(g, t, lambda r: r[0].__setitem__(r[0].index("y"), "x"))),
        ["bad.csv", "['x'] more than once"],
    ),
    "csv: NaN joint value": (
        lambda t, g: read_csv(edited(g, t, lambda r: set_cell(r, 3, "elbow_joint", "nan"))),
        ["bad.csv", "row 3", "'elbow_joint'", "'nan'", "finite"],
    ),
    "csv: inf position": (
        lambda t, g: read_csv(edited(g, t, lambda r: set_cell(r, 5, "y", "inf"))),
        ["bad.csv", "row 5", "'y'", "'inf'", "finite"],
    ),
    "csv: string in a numeric column": (
        lambda t, g: read_csv(edited(g, t, lambda r: set_cell(r, 2, "x", "12m"))),
        ["bad.csv", "row 2", "'x'", "'12m'", "not a number"],
    ),
    "csv: word in a joint column": (
        lambda t, g: read_csv(edited(g, t, lambda r: set_cell(r, 7, "wrist_1_joint", "n/a"))),
        ["bad.csv", "row 7", "'wrist_1_joint'", "'n/a'", "not a number"],
    ),
    "csv: short row": (
        lambda t, g: read_csv(edited(g, t, lambda r: r[4].pop())),
        ["bad.csv", "row 4 has", "fields; the header has"],
    ),
    "csv: millimetres given as metres": (
        lambda t, g: read_csv(edited(g, t, scaled_positions(1000.0))),
        ["bad.csv", "row", "column '", "look like millimetres", 'position_unit="mm"'],
    ),
    "csv: metres read as millimetres (spread)": (
        lambda t, g: check_measurements(
            load_model("ur10", ["tool0"]), read_csv(g / "data.csv", CsvOptions(length_unit="mm"))
        ),
        ["times less", "metres read as millimetres", 'position_unit="m"'],
    ),
    "csv: positions in a unit 35 times too small (spread)": (
        lambda t, g: check_measurements(
            load_model("ur10", ["tool0"]), read_csv(edited(g, t, scaled_positions(35.0)))
        ),
        ["times more", "millimetres (or another unit) read as metres", 'position_unit="mm"'],
    ),
    "csv: quaternion not unit": (
        lambda t, g: read_csv(edited(g, t, lambda r: set_cell(r, 6, "qw", "3.0"))),
        ["bad.csv", "row 6", "'qx', 'qy', 'qz', 'qw'", "norm", "within 0.001 of 1"],
    ),
    "csv: zero quaternion": (
        lambda t, g: read_csv(
            edited(g, t, lambda r: [set_cell(r, 2, c, "0") for c in ("qx", "qy", "qz", "qw")])
        ),
        ["bad.csv", "row 2", "norm 0", "unit quaternion"],
    ),
    "csv: part of a quaternion": (
        lambda t, g: read_csv(
            edited(g, t, lambda r: [row.pop(r[0].index("qw")) for row in r[::-1]])
        ),
        ["bad.csv", "part of the quaternion columns", "lacks ['qw']"],
    ),
    "csv: roll-pitch-yaw in degrees": (
        lambda t, g: read_csv(
            file(t, "bad.csv", f"{JOINTS},x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0.5,0.1,0.2,90,0,0\n")
        ),
        ["bad.csv", "row 1", "'roll'", "90 rad", 'orientation_unit="deg"'],
    ),
    "csv: two orientations": (
        lambda t, g: read_csv(
            edited(
                g,
                t,
                lambda r: [
                    row.extend(["0", "0", "0"]) if i else row.extend(["roll", "pitch", "yaw"])
                    for i, row in enumerate(r)
                ],
            )
        ),
        ["bad.csv", "two orientations", "give one"],
    ),
    "csv: negative sigma": (
        lambda t, g: read_csv(
            edited(
                g,
                t,
                lambda r: [
                    row.append("-1" if i == 3 else "0.001" if i else "sigma")
                    for i, row in enumerate(r)
                ],
            )
        ),
        ["bad.csv", "row 3", "'sigma'", "'-1'", "> 0"],
    ),
    "csv: empty frame field": (
        lambda t, g: read_csv(
            edited(
                g,
                t,
                lambda r: [
                    row.append("" if i == 2 else "tool0" if i else "frame")
                    for i, row in enumerate(r)
                ],
            )
        ),
        ["bad.csv", "row 2", "empty 'frame'"],
    ),
    "csv: not UTF-8": (
        lambda t, g: read_csv(file(t, "bad.csv", b"x,y,z\n\xff,0,0\n")),
        ["bad.csv", "cannot read"],
    ),
    "csv: unknown length unit": (
        lambda t, g: read_csv(g / "data.csv", CsvOptions(length_unit="inch")),
        ["length unit 'inch'", "['m', 'mm']"],
    ),
    "csv: joint columns of another robot": (
        lambda t, g: check_measurements(load_model("z1", ["link06"]), read_csv(g / "data.csv")),
        ["lack the joint column(s) ['joint1'", "the data have ['shoulder_pan_joint'"],
    ),
    "csv: degrees in joint columns": (
        lambda t, g: check_measurements(
            load_model("ur10", ["tool0"]),
            read_csv(edited(g, t, lambda r: set_cell(r, 4, "elbow_joint", "170.0"))),
        ),
        ["'elbow_joint'", "170 rad", "look like degrees", 'revolute_unit="deg"'],
    ),
    # column maps
    "column map: not YAML": (
        lambda t, g: read_column_map(file(t, "map.yaml", "columns: {x: [\n")),
        ["map.yaml", "not valid YAML", "line"],
    ),
    "column map: unknown key": (
        lambda t, g: read_column_map(file(t, "map.yaml", "colums: {x: X}\n")),
        ["map.yaml", "unknown key 'colums'", "allowed"],
    ),
    "column map: duplicate key": (
        lambda t, g: read_column_map(file(t, "map.yaml", "columns: {x: X, x: Y}\n")),
        ["map.yaml", "'x' is given twice", "line 1"],
    ),
    "column map: unknown unit": (
        lambda t, g: read_column_map(file(t, "map.yaml", "length_unit: inch\n")),
        ["map.yaml", "length unit 'inch'", "['m', 'mm']"],
    ),
    "column map: a column the file lacks": (
        lambda t, g: read_csv(g / "data.csv", CsvOptions(columns={"x": "X_mm"})),
        ["data.csv", "'X_mm'", "no column", "header"],
    ),
    # API arguments
    "api: negative noise_m": (
        lambda t, g: IdentifyOptions(noise_m=-1e-3),
        ["noise_m = -0.001", "positive"],
    ),
    "api: unknown loss": (
        lambda t, g: IdentifyOptions(loss="l2"),
        ["loss = 'l2'", "allowed", "huber"],
    ),
    "api: max_iterations 0": (
        lambda t, g: IdentifyOptions(max_iterations=0),
        ["max_iterations = 0", ">= 1"],
    ),
    "api: negative simulation noise": (
        lambda t, g: _simulate(noise_m=-1.0),
        ["noise_m = -1.0", ">= 0"],
    ),
    "api: zero configurations": (
        lambda t, g: random_configurations(
            load_model("ur10", ["tool0"]), 0, np.random.default_rng(0)
        ),
        ["0", "integer >= 1"],
    ),
    "api: a robot from a number": (
        lambda t, g: load_model(42, ["tool0"]),
        ["from a int", "path, URDF text"],
    ),
    "api: NaN positions": (
        lambda t, g: MeasurementSet(("j",), [[0.0]], [[np.nan, 0, 0]]),
        ["positions", "NaN"],
    ),
    "api: wrong number of error values": (
        lambda t, g: ErrorParameters(error_layout(load_model("ur10", ["tool0"])), np.zeros(3)),
        ["3 error values", "42"],
    ),
    "api: poses asked of position data": (
        lambda t, g: _identify(g, "points.csv", measure="pose"),
        ["positions only", 'measure="position"'],
    ),
    "api: unknown example-robot-data robot": (
        lambda t, g: load_model("ur99", ["tool0"]),
        ["'ur99'", "ur10"],
    ),
    "api: one pose": (
        lambda t, g: _identify(g, "data.csv", rows=[0]),
        ["1 measurement gives 6 equations", "measure at least"],
    ),
    "api: copies of one pose": (
        lambda t, g: _identify(g, "data.csv", rows=[3] * 40),
        ["only 1 distinct", "different configurations"],
    ),
}


def _only_modules(tmp) -> Path:
    folder = catalog_with(tmp, "Jr1.yaml", None)
    for template in folder.glob("J*.yaml"):
        template.unlink()
    return folder


def _simulate(**options):
    model = load_model("ur10", ["tool0"])
    rng = np.random.default_rng(0)
    return simulate_measurements(model, random_configurations(model, 3, rng), rng, **options)


def _identify(good, name, rows=None, measure=None):
    model = load_model("ur10", ["tool0"])
    data = read_csv(good / name)
    data = data.subset(rows) if rows is not None else data
    return identify(Problem(model, data, error_layout(model), measure=measure))


@pytest.mark.parametrize("name", sorted(API))
def test_library_refuses(name, good, tmp_path, capfd):
    action, fragments = API[name]
    with pytest.raises(ModcalError) as info:
        action(tmp_path, good)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert "\n" not in message
    assert capfd.readouterr().err == ""  # nothing printed around it (urdfdom, warnings)


def test_error_kinds_are_also_the_builtin_ones():
    with pytest.raises(ValueError):
        IdentifyOptions(loss="l2")
    with pytest.raises(KeyError):
        load_model("ur10", ["tool9"])
    assert issubclass(InvalidValueError, ModcalError) and issubclass(UnknownNameError, ModcalError)


# -- command-line cases: name -> (argv(tmp, good), fragments) --------------------------------------
def _same_data_as_mm(tmp, good) -> Path:
    return edited(good, tmp, scaled_positions(1000.0))


CLI = {
    "cli: --noise-mm negative (simulate)": (
        lambda t, g: [
            "simulate",
            "ur10",
            "--tool",
            "tool0",
            "--poses",
            "5",
            "--noise-mm",
            "-1",
            "-o",
            t / "x.csv",
        ],
        ["--noise-mm -1", ">= 0", "(mm)"],
    ),
    "cli: --noise-mm zero (calibrate)": (
        lambda t, g: ["calibrate", "ur10", g / "data.csv", "--tool", "tool0", "--noise-mm", "0"],
        ["--noise-mm 0", "> 0"],
    ),
    "cli: --noise-mrad NaN": (
        lambda t, g: [
            "calibrate",
            "ur10",
            g / "data.csv",
            "--tool",
            "tool0",
            "--noise-mrad",
            "nan",
        ],
        ["--noise-mrad nan", "finite"],
    ),
    "cli: --poses 0": (
        lambda t, g: ["simulate", "ur10", "--tool", "tool0", "--poses", "0", "-o", t / "x.csv"],
        ["--poses 0", ">= 1"],
    ),
    "cli: --error-mm negative": (
        lambda t, g: [
            "simulate",
            "ur10",
            "--tool",
            "tool0",
            "--poses",
            "3",
            "--error-mm",
            "-2",
            "-o",
            t / "x.csv",
        ],
        ["--error-mm -2", ">= 0"],
    ),
    "cli: select-poses --contacts with two tools": (
        lambda t, g: [
            "select-poses",
            "ur10",
            "--tool",
            "tool0,wrist_3_link",
            "--contacts",
            "flush",
            "--choose",
            "3",
            "-o",
            t / "x.csv",
        ],
        ["--tool tool0,wrist_3_link", "one frame", "'frame' column"],
    ),
    "cli: --max-iterations 0": (
        lambda t, g: [
            "calibrate",
            "ur10",
            g / "data.csv",
            "--tool",
            "tool0",
            "--max-iterations",
            "0",
        ],
        ["--max-iterations 0", ">= 1"],
    ),
    "cli: --max-std negative": (
        lambda t, g: ["calibrate", "ur10", g / "data.csv", "--tool", "tool0", "--max-std", "-1"],
        ["--max-std -1", ">= 0"],
    ),
    "cli: --magnification 0": (
        lambda t, g: ["view", "ur10", "--magnification", "0", "--html", t / "v.html"],
        ["--magnification 0", "> 0"],
    ),
    "cli: --device-frame of two numbers": (
        lambda t, g: [
            "simulate",
            "ur10",
            "--tool",
            "tool0",
            "--poses",
            "3",
            "--device-frame",
            "1,2",
            "-o",
            t / "x.csv",
        ],
        ["--device-frame '1,2'", "six numbers"],
    ),
    "cli: --configuration not numbers": (
        lambda t, g: ["view", "ur10", "--configuration", "a,b", "--html", t / "v.html"],
        ["--configuration 'a,b'", "numbers"],
    ),
    "cli: --markers not numbers": (
        lambda t, g: ["calibrate", "ur10", g / "data.csv", "--tool", "tool0", "--markers", "a"],
        ["--markers", "'a'", "1, 2"],
    ),
    "cli: --in-place on a robot name": (
        lambda t, g: ["calibrate", "ur10", g / "data.csv", "--tool", "tool0", "--in-place"],
        ["--in-place", "URDF file", "'ur10'"],
    ),
    "cli: --validation-poses without a file": (
        lambda t, g: [
            "simulate",
            "ur10",
            "--tool",
            "tool0",
            "--poses",
            "3",
            "--validation-poses",
            "3",
            "-o",
            t / "x.csv",
        ],
        ["--validation-poses", "--validation-out"],
    ),
    "cli: --tool unknown": (
        lambda t, g: ["calibrate", "ur10", g / "data.csv", "--tool", "tool9"],
        ["'tool9'", "did you mean 'tool0'", "modcal frames ROBOT"],
    ),
    "cli: --tool on the root link": (
        lambda t, g: [
            "simulate",
            "panda",
            "--tool",
            "panda_link0",
            "--poses",
            "10",
            "-o",
            t / "b.csv",
        ],
        ["'panda_link0'", "root link"],
    ),
    "cli: --units mm on metre data": (
        lambda t, g: ["calibrate", "ur10", g / "data.csv", "--tool", "tool0", "--units", "mm"],
        ["data.csv", "times less", "--position-units m"],
    ),
    "cli: millimetre data without --units": (
        lambda t, g: ["calibrate", "ur10", _same_data_as_mm(t, g), "--tool", "tool0"],
        ["bad.csv", "look like millimetres", "--position-units mm"],
    ),
    "cli: --validate in other units": (
        lambda t, g: [
            "calibrate",
            "ur10",
            _same_data_as_mm(t, g),
            "--tool",
            "tool0",
            "--units",
            "mm",
            "--validate",
            g / "valid.csv",
        ],
        ["valid.csv", "times less", "--position-units m"],
    ),
    "cli: pose asked of position data (evaluate)": (
        lambda t, g: ["evaluate", "ur10", g / "points.csv", "--tool", "tool0", "--measure", "pose"],
        ["positions only", "--measure position"],
    ),
    "cli: joint beyond its limit": (
        lambda t, g: [
            "calibrate",
            "ur10",
            edited(g, t, lambda r: set_cell(r, 3, "elbow_joint", "7.5")),
            "--tool",
            "tool0",
        ],
        ["bad.csv", "data row 2 (0-based)", "'elbow_joint'", "7.5 rad", "beyond its limits"],
    ),
    "cli: frame column names an unknown frame": (
        lambda t, g: [
            "calibrate",
            "ur10",
            edited(
                g,
                t,
                lambda r: [
                    row.append("tool9" if i == 4 else "tool0" if i else "frame")
                    for i, row in enumerate(r)
                ],
            ),
            "--tool",
            "tool0",
        ],
        ["bad.csv", "frame(s) ['tool9']", "not measured", "['tool0']"],
    ),
    "cli: robot file missing": (
        lambda t, g: ["calibrate", t / "nothing.urdf", g / "data.csv", "--tool", "tool0"],
        ["nothing.urdf", "does not exist"],
    ),
    "cli: data file missing": (
        lambda t, g: ["calibrate", "ur10", t / "nothing.csv", "--tool", "tool0"],
        ["nothing.csv", "cannot read"],
    ),
    "cli: column map not YAML": (
        lambda t, g: [
            "calibrate",
            "ur10",
            g / "data.csv",
            "--tool",
            "tool0",
            "--columns",
            file(t, "map.yaml", "columns: [\n"),
        ],
        ["map.yaml", "not valid"],
    ),
    "cli: registration report not JSON": (
        lambda t, g: [
            "evaluate",
            "ur10",
            g / "data.csv",
            "--tool",
            "tool0",
            "--registration",
            file(t, "r.json", "{not json"),
        ],
        ["--registration", "r.json", "not a modcal calibrate report"],
    ),
    "cli: registration report without the section": (
        lambda t, g: [
            "evaluate",
            "ur10",
            g / "data.csv",
            "--tool",
            "tool0",
            "--registration",
            file(t, "r.json", '{"model": "ur10"}'),
        ],
        ["r.json", "'registration' section"],
    ),
    "cli: bad catalog template": (
        lambda t, g: [
            "aim2urdf",
            ROOT / "examples" / "paper_scara.yaml",
            "-o",
            t / "s.urdf",
            "--catalog",
            lr1(t, "size: large", "size: huge"),
        ],
        ["Lr1.yaml", "size 'huge'", "large, small"],
    ),
    "cli: AIM with a typo": (
        lambda t, g: [
            "aim2urdf",
            file(t, "bad.yaml", KEYED.replace("ports:", "prots:", 1)),
            "-o",
            t / "s.urdf",
        ],
        ["bad.yaml", "unknown keys ['prots']", "allowed"],
    ),
    "cli: malformed URDF": (
        lambda t, g: [
            "simulate",
            urdf(t, robot_with('parent link="a"', 'parent link="x"')),
            "--tool",
            "b",
            "--poses",
            "3",
            "-o",
            t / "x.csv",
        ],
        ["bad.urdf", "parent link 'x'", "not defined"],
    ),
    "cli: output is the data file": (
        lambda t, g: ["calibrate", "ur10", g / "data.csv", "--tool", "tool0", "-o", g / "data.csv"],
        ["data.csv", "also an input"],
    ),
    "cli: two outputs the same file": (
        lambda t, g: [
            "calibrate",
            "ur10",
            g / "data.csv",
            "--tool",
            "tool0",
            "-o",
            t / "same",
            "--report",
            t / "same",
        ],
        ["same", "same file"],
    ),
    "cli: output folder missing": (
        lambda t, g: [
            "calibrate",
            "ur10",
            g / "data.csv",
            "--tool",
            "tool0",
            "--report",
            t / "no" / "r.json",
        ],
        ["r.json", "does not exist"],
    ),
    "cli: three poses": (
        lambda t, g: [
            "calibrate",
            "ur10",
            edited(g, t, lambda r: r.__delitem__(slice(4, None))),
            "--tool",
            "tool0",
        ],
        ["3 measurements give 18 equations", "measure at least"],
    ),
    "cli: frames of a missing robot": (
        lambda t, g: ["frames", t / "nothing.urdf"],
        ["nothing.urdf", "does not exist"],
    ),
}


@pytest.mark.parametrize("name", sorted(CLI))
def test_command_line_refuses(name, good, tmp_path, capsys):
    argv, fragments = CLI[name]
    before = sorted(os.listdir(good))
    code = main([str(a) for a in argv(tmp_path, good)])
    out, err = capsys.readouterr()
    assert code == 1, (code, out, err)
    assert err.count("\n") == 1 and err.startswith("modcal: error: ") and "Traceback" not in err, (
        err
    )
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    assert (
        "_m =" not in err and "noise_m" not in err and "max_std" not in err
    )  # flags, not parameter names
    assert sorted(os.listdir(good)) == before


DAMPING = '<dynamics damping="wide"/>'


def test_no_stray_cpp_output_in_a_fresh_process(tmp_path):
    """urdfdom writes to the process's stderr itself; a new process shows whether any line escapes:
    a URDF that is not XML, one our checks refuse, and one only urdfdom refuses (a joint's
    damping)."""
    robots = {
        "not.urdf": "this is not XML",
        "origin.urdf": robot_with('xyz="0 0 0.1"', 'xyz="0 0 zero"'),
        "damping.urdf": robot_with("<axis", DAMPING + "<axis"),
    }
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    )
    for name, text in robots.items():
        robot = file(tmp_path, name, text)
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "modcal_pin.cli",
                "simulate",
                str(robot),
                "--tool",
                "b",
                "--poses",
                "3",
                "-o",
                str(tmp_path / "x.csv"),
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
        assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
        assert done.stderr.startswith("modcal: error: ") and name in done.stderr, done.stderr
    assert (
        "damping value (wide)" in done.stderr
    )  # urdfdom's reason, not "not a valid URDF model" alone
    assert not (tmp_path / "x.csv").exists()


def test_urdfdom_refusals_keep_their_reason(tmp_path, capfd):
    """What the checks before Pinocchio let through and urdfdom refuses: its reason, none of its
    console."""
    with pytest.raises(ModcalError) as info:
        from_urdf_file(urdf(tmp_path, robot_with("<axis", DAMPING + "<axis")), ["b"])
    assert "bad.urdf" in str(info.value) and "wide" in str(info.value), info.value
    assert capfd.readouterr().err == ""


def test_the_corpus_is_large_enough():
    assert len(API) + len(CLI) >= 60
