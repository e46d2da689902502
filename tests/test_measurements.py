import io

import numpy as np
import pytest

from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.measurements import MeasurementSet, read_csv, write_csv

from conftest import arm, dataset, perturbed

HEADER = "j1,j2,x,y,z,qx,qy,qz,qw\n"


def read(text, **kw):
    return read_csv(io.StringIO(text), **kw)


def test_round_trip_is_exact(tmp_path):
    truth, _ = perturbed(arm("ur10"))
    data = dataset(truth, 20, seed=1, noise_m=1e-4, noise_rad=1e-3)
    path = tmp_path / "data.csv"
    write_csv(path, data)
    back = read_csv(path)
    assert back.joint_names == data.joint_names and back.measure == "pose"
    assert np.array_equal(back.joint_values, data.joint_values)
    assert np.array_equal(back.positions, data.positions)
    assert np.allclose(back.rotations, data.rotations, atol=1e-15)
    header = path.read_text().splitlines()[0].split(",")
    assert header[-7:] == ["x", "y", "z", "qx", "qy", "qz", "qw"]


def test_frame_column_and_positions_only(tmp_path):
    data = MeasurementSet(("a",), [[0.1], [0.2]], [[1, 2, 3], [4, 5, 6]], None, ("f1", "f2"))
    path = tmp_path / "d.csv"
    write_csv(path, data)
    back = read_csv(path)
    assert back.frames == ("f1", "f2") and back.measure == "position"
    assert list(back.frame_index_for(["f2", "f1"])) == [1, 0]
    with pytest.raises(UnknownNameError, match=r"\['f2'\].*not measured"):
        back.frame_index_for(["f1"])
    with pytest.raises(InvalidValueError, match="positions only.*--measure position"):
        back.as_measure("pose")
    one = MeasurementSet(("a",), [[0.1]], [[1, 2, 3]])
    with pytest.raises(InvalidValueError, match="several frames.*'frame' column"):
        one.frame_index_for(["f1", "f2"])


def test_units_are_converted_at_the_edge():
    text = "torso,elbow,x,y,z\n100,90,1000,-500,250\n"
    data = read(text, length_unit="mm", angle_unit="deg", prismatic_joints=["torso"])
    assert np.allclose(data.joint_values, [[0.1, np.pi / 2]])
    assert np.allclose(data.positions, [[1.0, -0.5, 0.25]])


@pytest.mark.parametrize("text,message", [
    ("", "empty"),
    ("j1,x,y,z\n", "no data rows"),
    ("j1,x,y\n0,1,2\n", r"lacks column\(s\) \['z'\]"),
    ("j1,x,y,z,qx,qy\n0,0,0,0,0,0\n", "only part of the quaternion"),
    ("j1,j1,x,y,z\n0,0,0,0,0\n", "repeats a column"),
    ("j1,x,y,z\n0,0,0\n", "row 1 has 3 fields"),
    ("j1,x,y,z\n0,0,0,0\nabc,0,0,0\n", r"row 2, column 'j1': 'abc' is not a number"),
    ("j1,x,y,z\nnan,0,0,0\n", r"row 1, column 'j1': 'nan' is not a finite number"),
    (HEADER + "0,0,0,0,0,0,0,0,2\n", "norm 2.*unit quaternion"),
    ("j1,x,y,z\n0,1200,0,0\n", "look like millimetres.*--units mm"),
    ("j1,x,y,z,frame\n0,0,0,0,\n", "empty 'frame'"),
])
def test_bad_files_get_clear_errors(text, message):
    with pytest.raises(InvalidValueError, match=message):
        read(text)


def test_bad_units_and_missing_file(tmp_path):
    with pytest.raises(InvalidValueError, match="length unit 'cm'"):
        read("j1,x,y,z\n0,0,0,0\n", length_unit="cm")
    with pytest.raises(ModcalError, match="cannot read measurement file"):
        read_csv(tmp_path / "nope.csv")


def test_values_for_checks_joints_and_plausible_units():
    data = read("j1,j2,x,y,z\n0.1,200,0,0,0\n")
    assert np.allclose(data.values_for(["j2", "j1"]), [[200, 0.1]])
    with pytest.raises(UnknownNameError, match=r"lack the joint column\(s\) \['j3'\]"):
        data.values_for(["j1", "j3"])
    with pytest.raises(InvalidValueError, match="'j2' reaches 200 rad; values look like degrees"):
        data.values_for(["j1", "j2"], ["revolute", "revolute"])
    with pytest.raises(InvalidValueError, match="look like millimetres"):
        data.values_for(["j2"], ["prismatic"])


def test_measurement_set_validates_shapes():
    with pytest.raises(InvalidValueError, match=r"positions have shape \(2, 2\)"):
        MeasurementSet(("a",), [[0], [1]], [[0, 0], [1, 1]])
    with pytest.raises(InvalidValueError, match=r"joint values have shape \(1, 1\); expected \(2, 1\)"):
        MeasurementSet(("a",), [[0]], [[0, 0, 0], [1, 1, 1]])
    with pytest.raises(InvalidValueError, match="NaN"):
        MeasurementSet(("a",), [[np.nan]], [[0, 0, 0]])
    data = MeasurementSet(("a",), [[0]], [[0, 0, 0]])
    with pytest.raises(ValueError):
        data.positions[0, 0] = 1.0
