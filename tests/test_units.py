"""Units per kind of column: positions, prismatic joints, revolute joints and orientation angles each
have their own (read_csv keyword, column-map key, command-line flag, all three alike); the shorthands
``length_unit`` / ``--units`` and ``angle_unit`` / ``--angle-units`` set the kinds not given."""

import io

import numpy as np
import pinocchio as pin
import pytest
from conftest import arm

from modcal_pin.cli import main
from modcal_pin.exceptions import InvalidValueError
from modcal_pin.measurements.column_maps import read_column_map
from modcal_pin.measurements.measurement_files import CsvOptions, read_csv
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import simulate_measurements

TEXT = "torso,elbow,x,y,z,roll,pitch,yaw\n0.25,90,1.2,-0.5,0.25,0.1,0.2,0.3\n"
RAW_TORSO, RAW_ELBOW, RAW_XYZ, RAW_RPY = (
    0.25,
    90.0,
    np.array([1.2, -0.5, 0.25]),
    np.array([0.1, 0.2, 0.3]),
)
MM, DEG = 1e-3, np.pi / 180


def read(**units):
    return read_csv(io.StringIO(TEXT), CsvOptions(prismatic_joints=["torso"], **units))


def scaled(data, torso, elbow, xyz, rpy):
    """Whether the data are the raw file values times these unit factors."""
    return (
        np.allclose(
            data.joint_values, [[RAW_TORSO * torso, RAW_ELBOW * elbow]], rtol=1e-15, atol=0.0
        )
        and np.allclose(data.positions, [RAW_XYZ * xyz], rtol=1e-15, atol=0.0)
        and np.allclose(pin.rpy.matrixToRpy(data.rotations[0]), RAW_RPY * rpy, rtol=1e-12, atol=0.0)
    )


@pytest.mark.parametrize(
    "units, factors",
    [
        ({}, (1, 1, 1, 1)),
        (
            {"position_unit": "mm", "revolute_unit": "deg"},
            (1, DEG, MM, 1),
        ),  # TIAGo: torso m, rpy rad
        (
            {"length_unit": "mm", "angle_unit": "deg"},
            (MM, DEG, MM, DEG),
        ),  # the shorthands: both kinds each
        ({"length_unit": "mm", "prismatic_unit": "m"}, (1, 1, MM, 1)),  # a kind's own unit beats it
        ({"angle_unit": "deg", "orientation_unit": "rad"}, (1, DEG, 1, 1)),
        ({"prismatic_unit": "mm", "orientation_unit": "deg"}, (MM, 1, 1, DEG)),
    ],
)
def test_each_kind_of_column_has_its_own_unit(units, factors):
    assert scaled(read(**units), *factors)


def test_the_column_map_says_the_same(tmp_path):
    (tmp_path / "map.yaml").write_text(
        "position_unit: mm\nrevolute_unit: deg\nprismatic_unit: m\norientation_unit: rad\n"
    )
    options = read_column_map(tmp_path / "map.yaml")
    assert options == {
        "position_unit": "mm",
        "revolute_unit": "deg",
        "prismatic_unit": "m",
        "orientation_unit": "rad",
    }
    assert scaled(read(**options), 1, DEG, MM, 1)


@pytest.mark.parametrize(
    "units, message",
    [
        ({"position_unit": "cm"}, r"position unit 'cm'; allowed: \['m', 'mm'\]"),
        ({"prismatic_unit": "inch"}, r"prismatic unit 'inch'; allowed: \['m', 'mm'\]"),
        ({"revolute_unit": "grad"}, r"revolute unit 'grad'; allowed: \['rad', 'deg'\]"),
        ({"orientation_unit": "m"}, r"orientation unit 'm'; allowed: \['rad', 'deg'\]"),
    ],
)
def test_unknown_units_are_refused_by_name(units, message, tmp_path):
    with pytest.raises(InvalidValueError, match=message):
        read(**units)
    key, value = next(iter(units.items()))
    (tmp_path / "map.yaml").write_text(f"{key}: {value}\n")
    with pytest.raises(InvalidValueError, match="map.yaml.*" + message):
        read_column_map(tmp_path / "map.yaml")


@pytest.fixture(scope="module")
def tiago_file(tmp_path_factory):
    """Noise-free poses of TIAGo's nominal arm written as a tracker might: positions in mm, the
    prismatic torso in m, the revolute joints in degrees, roll, pitch, yaw in radians."""
    model = arm("tiago_no_hand")
    rng = np.random.default_rng(3)
    data = simulate_measurements(model, random_configurations(model, 12, rng), rng, "pose")
    degrees = [
        v if kind == "prismatic" else np.degrees(v)
        for v, kind in zip(data.joint_values.T, model.joint_kinds)
    ]
    rpy = np.array([pin.rpy.matrixToRpy(R) for R in data.rotations])
    lines = [",".join(list(model.joints) + ["x", "y", "z", "roll", "pitch", "yaw"])]
    for n in range(len(data)):
        lines.append(
            ",".join(
                repr(float(v))
                for v in [*(d[n] for d in degrees), *(data.positions[n] * 1e3), *rpy[n]]
            )
        )
    path = tmp_path_factory.mktemp("units") / "tiago.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def evaluate_line(capsys, path, *flags):
    code = main(
        ["evaluate", "tiago_no_hand", str(path), "--tool", "arm_tool_link", *map(str, flags)]
    )
    out, err = capsys.readouterr()
    return code, out, err


def rms_mm(out: str) -> float:
    return float(out.split("RMS position error ")[1].split(" mm")[0])


def test_the_command_line_reads_each_kind_in_its_unit(tiago_file, capsys, tmp_path):
    code, out, err = evaluate_line(
        capsys, tiago_file, "--position-units", "mm", "--revolute-units", "deg"
    )
    assert code == 0 and rms_mm(out) < 1e-6, err  # the nominal robot, exactly
    code, out, err = evaluate_line(capsys, tiago_file, "--units", "mm", "--angle-units", "deg")
    assert code == 0 and rms_mm(out) > 10, out  # the shorthands convert the torso too
    # the command line beats the column map, kind by kind
    (tmp_path / "map.yaml").write_text("length_unit: mm\nangle_unit: deg\n")
    code, out, err = evaluate_line(
        capsys,
        tiago_file,
        "--columns",
        tmp_path / "map.yaml",
        "--prismatic-units",
        "m",
        "--orientation-units",
        "rad",
    )
    assert code == 0 and rms_mm(out) < 1e-6, err


def test_an_unknown_unit_on_the_command_line_is_a_usage_error(tiago_file, capsys):
    code, _, err = evaluate_line(capsys, tiago_file, "--revolute-units", "grad")
    assert code == 2 and "argument --revolute-units: invalid choice: 'grad'" in err
