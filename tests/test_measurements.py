import io
import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import arm, dataset, perturbed

from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.measurements.column_maps import read_column_map
from modcal_pin.measurements.measurement_files import CsvOptions, read_csv, write_csv
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.robot.spatial import matrix_to_quaternion, rpy_to_matrix

HEADER = "j1,j2,x,y,z,qx,qy,qz,qw\n"


def read(text, **kw):
    return read_csv(io.StringIO(text), CsvOptions(**kw))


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
    with pytest.raises(InvalidValueError, match='positions only.*measure="position"'):
        back.as_measure("pose")
    one = MeasurementSet(("a",), [[0.1]], [[1, 2, 3]])
    with pytest.raises(InvalidValueError, match="several frames.*'frame' column"):
        one.frame_index_for(["f1", "f2"])


def test_units_are_converted_at_the_edge():
    text = "torso,elbow,x,y,z\n100,90,1000,-500,250\n"
    data = read(text, length_unit="mm", angle_unit="deg", prismatic_joints=["torso"])
    assert np.allclose(data.joint_values, [[0.1, np.pi / 2]])
    assert np.allclose(data.positions, [[1.0, -0.5, 0.25]])


@pytest.mark.parametrize(
    "text,message",
    [
        ("", "empty"),
        ("j1,x,y,z\n", "no data rows"),
        ("j1,x,y\n0,1,2\n", r"lacks column\(s\) \['z'\]"),
        ("j1,x,y,z,qx,qy\n0,0,0,0,0,0\n", "only part of the quaternion"),
        ("j1,j1,x,y,z\n0,0,0,0,0\n", "more than once"),
        ("j1,x,y,z\n0,0,0\n", "row 1 has 3 fields"),
        ("j1,x,y,z\n0,0,0,0\nabc,0,0,0\n", r"row 2, column 'j1': 'abc' is not a number"),
        ("j1,x,y,z\nnan,0,0,0\n", r"row 1, column 'j1': 'nan' is not a finite number"),
        (HEADER + "0,0,0,0,0,0,0,0,2\n", "norm 2.*unit quaternion"),
        ("j1,x,y,z\n0,1200,0,0\n", 'look like millimetres.*position_unit="mm"'),
        ("j1,x,y,z,frame\n0,0,0,0,\n", "empty 'frame'"),
    ],
)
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
    with pytest.raises(
        InvalidValueError, match=r"joint values have shape \(1, 1\); expected \(2, 1\)"
    ):
        MeasurementSet(("a",), [[0]], [[0, 0, 0], [1, 1, 1]])
    with pytest.raises(InvalidValueError, match="NaN"):
        MeasurementSet(("a",), [[np.nan]], [[0, 0, 0]])
    data = MeasurementSet(("a",), [[0]], [[0, 0, 0]])
    with pytest.raises(ValueError):
        data.positions[0, 0] = 1.0


# --- orientation as roll, pitch, yaw -------------------------------------------------------------

rng = np.random.default_rng(11)


def csv_row(*values):
    return ",".join(repr(float(v)) for v in values)


def random_rpy(n):
    return rng.uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi], size=(n, 3))


def test_rpy_matches_pinocchio_and_inverts():
    rpy = random_rpy(50)
    R = rpy_to_matrix(rpy)
    assert R.shape == (50, 3, 3)
    for angles, matrix in zip(rpy, R):
        assert np.allclose(matrix, pin.rpy.rpyToMatrix(*angles), atol=1e-15)
    # R = Rz(yaw) Ry(pitch) Rx(roll), written out for one case
    Rx, Ry, Rz = (pin.AngleAxis(a, np.eye(3)[k]).matrix() for k, a in enumerate((0.3, -0.4, 1.2)))
    assert np.allclose(rpy_to_matrix([0.3, -0.4, 1.2]), Rz @ Ry @ Rx, atol=1e-15)


def test_roll_pitch_yaw_columns_in_rad_and_deg():
    rpy = random_rpy(3)
    lines = "\n".join("0.1,1,2,3," + csv_row(*angles) for angles in rpy)
    data = read("j1,x,y,z,roll,pitch,yaw\n" + lines + "\n")
    assert data.measure == "pose"
    assert np.allclose(data.rotations, rpy_to_matrix(rpy), atol=1e-15)
    deg = np.degrees(rpy)
    lines = "\n".join("10,1,2,3," + csv_row(*angles) for angles in deg)
    data = read("j1,x,y,z,roll,pitch,yaw\n" + lines + "\n", angle_unit="deg")
    assert np.allclose(data.rotations, rpy_to_matrix(rpy), atol=1e-14)
    assert np.allclose(data.joint_values, np.radians(10))


def test_rpy_and_quaternion_files_agree():
    rpy = random_rpy(4)
    quats = matrix_to_quaternion(rpy_to_matrix(rpy))
    a = read(
        "j1,x,y,z,roll,pitch,yaw\n"
        + "".join("0,0,0,0," + csv_row(*angles) + "\n" for angles in rpy)
    )
    b = read("j1,x,y,z,qx,qy,qz,qw\n" + "".join("0,0,0,0," + csv_row(*q) + "\n" for q in quats))
    assert np.allclose(a.rotations, b.rotations, atol=1e-14)


@pytest.mark.parametrize(
    "text,message",
    [
        (
            "j1,x,y,z,roll,pitch\n0,0,0,0,0,0\n",
            r"only part of the roll-pitch-yaw columns.*lacks \['yaw'\]",
        ),
        (
            "j1,x,y,z,qx,qy,qz,qw,roll,pitch,yaw\n0,0,0,0,0,0,0,1,0,0,0\n",
            r"two orientations: \['qx', 'qy', 'qz', 'qw'\] and \['roll', 'pitch', 'yaw'\]",
        ),
        ("j1,x,y,z,roll,pitch,yaw,phix,phiy,phiz\n0,0,0,0,0,0,0,0,0,0\n", "two orientations"),
        (
            "j1,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n0,0,0,0,10,0,45\n",
            r"row 2, column 'yaw': 45 rad.*look like degrees",
        ),
    ],
)
def test_bad_orientation_columns(text, message):
    with pytest.raises(InvalidValueError, match=message):
        read(text)


# --- indexed markers (x1, y1, z1, ...) -----------------------------------------------------------

TWO_MARKERS = (
    "frame,x1,y1,z1,x2,y2,z2,j1,t\ntip_a,1,2,3,4,5,6,0.5,10\ntip_b,7,8,9,10,11,12,0.25,11\n"
)


def test_indexed_markers_expand_row_major():
    data = read(TWO_MARKERS, length_unit="mm")
    assert len(data) == 4 and data.measure == "position"
    assert data.joint_names == ("j1", "t")
    assert data.markers == ("1", "2", "1", "2")
    assert data.frames == ("tip_a", "tip_a", "tip_b", "tip_b")
    assert np.allclose(data.positions, 1e-3 * np.arange(1, 13).reshape(4, 3))
    assert np.array_equal(data.joint_values[:, 0], [0.5, 0.5, 0.25, 0.25])
    keys, index = data.point_keys(["tip_b", "tip_a"])
    assert keys == ("tip_a:1", "tip_a:2", "tip_b:1", "tip_b:2") and list(index) == [0, 1, 2, 3]


def test_one_indexed_marker_reads_like_plain_columns():
    rpy = random_rpy(2)
    body = "".join("0.1,1,2,3," + csv_row(*angles) + "\n" for angles in rpy)
    figaroh = read("j1,x1,y1,z1,phix1,phiy1,phiz1\n" + body)
    plain = read("j1,x,y,z,roll,pitch,yaw\n" + body)
    assert figaroh.markers == () and figaroh.joint_names == ("j1",)
    assert np.array_equal(figaroh.positions, plain.positions)
    assert np.array_equal(figaroh.rotations, plain.rotations)
    assert np.allclose(figaroh.rotations, rpy_to_matrix(rpy), atol=1e-15)


def test_per_marker_orientations():
    q = matrix_to_quaternion(rpy_to_matrix([0.1, 0.2, 0.3]))
    text = (
        "j1,x1,y1,z1,qx1,qy1,qz1,qw1,x2,y2,z2,roll2,pitch2,yaw2\n"
        "0,1,2,3," + csv_row(*q) + ",4,5,6,0.1,0.2,0.3\n"
    )
    data = read(text)
    assert data.measure == "pose" and data.markers == ("1", "2")
    assert np.allclose(data.rotations[0], data.rotations[1], atol=1e-15)
    with pytest.raises(
        InvalidValueError, match=r"markers \['1'\] have orientation columns but markers \['2'\]"
    ):
        read("j1,x1,y1,z1,roll1,pitch1,yaw1,x2,y2,z2\n0,0,0,0,0,0,0,0,0,0\n")
    with pytest.raises(
        InvalidValueError,
        match=r"only part of the phi columns \['phix2', 'phiy2', 'phiz2'\] of marker 2",
    ):
        read("j1,x1,y1,z1,x2,y2,z2,phix2,phiy2\n0,0,0,0,0,0,0,0,0\n")


def test_marker_selection():
    text = "j1,x1,y1,z1,x2,y2,z2,x3,y3,z3\n0.5,1,1,1,2,2,2,3,3,3\n0.6,4,4,4,5,5,5,6,6,6\n"
    picked = read(text, markers=[3, "1"])
    assert picked.markers == ("1", "3", "1", "3")
    assert np.array_equal(picked.positions[:, 0], [1, 3, 4, 6])
    one = read(text, markers=["2"])
    assert one.markers == () and np.array_equal(one.positions[:, 0], [2, 5])
    assert one.joint_names == ("j1",)
    with pytest.raises(
        InvalidValueError,
        match=r"selected marker\(s\) \[4\] are not in the file; available markers: "
        r"\[1, 2, 3\]",
    ):
        read(text, markers=[1, 4])
    with pytest.raises(InvalidValueError, match="marker 'a'"):
        read(text, markers=["a"])
    with pytest.raises(InvalidValueError, match="distinct marker numbers"):
        read(text, markers=[1, 1])
    with pytest.raises(InvalidValueError, match="no indexed marker columns"):
        read("j1,x,y,z\n0,0,0,0\n", markers=[1])


@pytest.mark.parametrize(
    "text,message",
    [
        (
            "j1,x1,y1,z1,x3,y3,z3\n0,0,0,0,0,0,0\n",
            r"numbered \[1, 3\]; they must be numbered contiguously from 1",
        ),
        ("j1,x2,y2,z2\n0,0,0,0\n", r"numbered \[2\]"),
        ("j1,x1,y1,z1,x2,y2\n0,0,0,0,0,0\n", r"marker 2 lacks column\(s\) \['z2'\]"),
        (
            "j1,x,y,z,x1,y1,z1\n0,0,0,0,0,0,0\n",
            r"mixes plain columns \['x', 'y', 'z'\] with indexed",
        ),
        ("j1,x1,y1,z1,roll,pitch,yaw\n0,0,0,0,0,0,0\n", "mixes plain columns"),
        ("j1,marker,x1,y1,z1\n0,a,0,0,0\n", "both a 'marker' column and indexed"),
        ("j1,x1,y1,z1\n0,0,,0\n", r"row 1, column 'y1': '' is not a number"),
    ],
)
def test_bad_indexed_marker_files(text, message):
    with pytest.raises(InvalidValueError, match=message):
        read(text)


# --- sigma columns ---------------------------------------------------------------------------------


def test_sigma_columns_and_units():
    iso = read("j1,x,y,z,sigma\n0,1,2,3,0.5\n0,1,2,3,2\n", length_unit="mm")
    assert np.allclose(iso.position_sigma, [[5e-4] * 3, [2e-3] * 3])
    axes = read("j1,x,y,z,sigma_x,sigma_y,sigma_z\n0,1,2,3,0.001,0.002,0.003\n")
    assert np.array_equal(axes.position_sigma, [[0.001, 0.002, 0.003]]) and axes.joint_names == (
        "j1",
    )
    mixed = read("j1,x,y,z,sigma\n0,1,2,3,0.5\n", length_unit="m", sigma_unit="mm")
    assert np.allclose(mixed.position_sigma, [[5e-4] * 3]) and np.allclose(
        mixed.positions, [[1, 2, 3]]
    )
    multi = read("j1,x1,y1,z1,x2,y2,z2,sigma\n0,0,0,0,1,1,1,0.001\n0,0,0,0,1,1,1,0.002\n")
    assert np.array_equal(multi.position_sigma[:, 0], [0.001, 0.001, 0.002, 0.002])
    with pytest.raises(ValueError):
        multi.position_sigma[0, 0] = 1.0
    assert read("j1,x,y,z\n0,0,0,0\n").position_sigma is None


@pytest.mark.parametrize(
    "text,message",
    [
        ("j1,x,y,z,sigma\n0,0,0,0,0.1\n0,0,0,0,0\n", r"row 2, column 'sigma': '0' is not > 0"),
        (
            "j1,x,y,z,sigma_x,sigma_y,sigma_z\n0,0,0,0,0.1,-0.1,0.1\n",
            r"row 1, column 'sigma_y': '-0.1' is not > 0",
        ),
        ("j1,x,y,z,sigma\n0,0,0,0,inf\n", "'inf' is not a finite number"),
        (
            "j1,x,y,z,sigma_x,sigma_y\n0,0,0,0,1,1\n",
            r"sigma columns \['sigma_x', 'sigma_y'\]; give either",
        ),
        ("j1,x,y,z,sigma,sigma_x,sigma_y,sigma_z\n0,0,0,0,1,1,1,1\n", "give either 'sigma'"),
        ("j1,x,y,z,sigma\n0,0,0,0,3\n", "sigmas reach 3 m; they look like millimetres"),
    ],
)
def test_bad_sigma(text, message):
    with pytest.raises(InvalidValueError, match=message):
        read(text)


def test_bad_sigma_unit():
    with pytest.raises(InvalidValueError, match=r"sigma unit 'um'; allowed: \['m', 'mm'\]"):
        read("j1,x,y,z\n0,0,0,0\n", sigma_unit="um")


# --- column mapping ----------------------------------------------------------------------------------

TRACKER = "Time,J1,J2,X_mm,Y_mm,Z_mm,Std\n0.0,10,20,1000,2000,3000,0.1\n"
TRACKER_MAP = {
    "x": "X_mm",
    "y": "Y_mm",
    "z": "Z_mm",
    "shoulder": "J1",
    "elbow": "J2",
    "sigma": "Std",
}


def test_column_mapping_renames_before_interpretation():
    data = read(TRACKER, columns=TRACKER_MAP, length_unit="mm", angle_unit="deg")
    assert data.joint_names == ("Time", "shoulder", "elbow")
    assert np.allclose(data.positions, [[1, 2, 3]])
    assert np.allclose(data.joint_values, [[0, np.radians(10), np.radians(20)]])
    assert np.allclose(data.position_sigma, [[1e-4] * 3])
    swapped = read("j1,x,y,z\n0,1,2,3\n", columns={"x": "y", "y": "x"})
    assert np.array_equal(swapped.positions, [[2, 1, 3]])


def test_column_mapping_errors():
    with pytest.raises(
        InvalidValueError, match=r"the file has no column 'W_mm'; its header: \['Time', 'J1'"
    ):
        read(TRACKER, columns={**TRACKER_MAP, "z": "W_mm"})
    with pytest.raises(InvalidValueError, match="maps both 'x' and 'y' to the file column 'X_mm'"):
        read(TRACKER, columns={"x": "X_mm", "y": "X_mm"})
    with pytest.raises(
        InvalidValueError, match="names a column 'x' but the file already has a column 'x'"
    ):
        read("j1,x,y,z,X\n0,0,0,0,0\n", columns={"x": "X"})
    with pytest.raises(
        InvalidValueError, match=r"row 1, column 'X_mm' \(mapped to 'x'\): 'oops' is not a number"
    ):
        read(TRACKER.replace("1000", "oops"), columns=TRACKER_MAP)
    with pytest.raises(InvalidValueError, match="names must be non-empty strings"):
        read(TRACKER, columns={"x": 3})


def test_tiago_like_file_with_mapped_sigma():
    header = (
        "x1,y1,z1,x2,y2,z2,x3,y3,z3,x4,y4,z4,torso_lift_joint,arm_1_joint,shipped_row,t_start_robot,"
        "t_end_robot,marker_std_mm\n"
    )
    rows = "".join(
        ",".join(f"0.{n}{m}" for m in range(12))
        + f",0.2,1.2,{n},1638287278.5,1638287285.2,0.{n + 1}\n"
        for n in range(3)
    )
    plain = read(header + rows)
    assert "marker_std_mm" in plain.joint_names and plain.position_sigma is None
    data = read(
        header + rows,
        columns={"sigma": "marker_std_mm"},
        sigma_unit="mm",
        prismatic_joints=["torso_lift_joint"],
    )
    assert len(data) == 12 and data.markers == ("1", "2", "3", "4") * 3
    assert data.joint_names == (
        "torso_lift_joint",
        "arm_1_joint",
        "shipped_row",
        "t_start_robot",
        "t_end_robot",
    )
    assert np.allclose(data.position_sigma[:, 0], np.repeat([1e-4, 2e-4, 3e-4], 4))
    assert np.allclose(data.positions[5], [0.13, 0.14, 0.15])
    assert read(header + rows, markers=[1]).markers == ()


# --- column-mapping files ----------------------------------------------------------------------------


def test_read_column_map_yaml_and_json(tmp_path):
    path = tmp_path / "map.yaml"
    path.write_text(
        "columns: {x: X_mm, y: Y_mm, z: Z_mm, shoulder: J1, elbow: J2, sigma: Std}\n"
        "length_unit: mm\nangle_unit: deg\nsigma_unit: mm\nmarkers: [1]\n"
    )
    kwargs = read_column_map(path)
    assert kwargs == {
        "columns": TRACKER_MAP,
        "length_unit": "mm",
        "angle_unit": "deg",
        "sigma_unit": "mm",
        "markers": [1],
    }
    short = tmp_path / "short.json"
    short.write_text(json.dumps({"columns": {"x": "X_mm", "y": "Y_mm", "z": "Z_mm"}}))
    assert read_column_map(short) == {"columns": {"x": "X_mm", "y": "Y_mm", "z": "Z_mm"}}
    kwargs.pop("markers")
    data = read(TRACKER, **kwargs)
    assert np.allclose(data.positions, [[1, 2, 3]]) and np.allclose(
        data.position_sigma, [[1e-4] * 3]
    )


@pytest.mark.parametrize(
    "name,text,message",
    [
        (
            "m.yaml",
            "columns: {x: X}\nunits: mm\n",
            r"m.yaml.*unknown key 'units'; allowed: \['columns', 'position_unit'",
        ),
        ("m.yaml", "columns: {x: [X\n", r"m.yaml' is not valid YAML/JSON"),
        ("m.json", '{"columns": {"x": "X",}}', r"m.json' is not valid YAML/JSON"),
        ("m.yaml", "- x\n- y\n", "must hold a mapping"),
        ("m.yaml", "length_unit: cm\n", r"length unit 'cm'; allowed"),
        ("m.yaml", "columns: [x, y]\n", "'columns' is a list"),
        ("m.yaml", "columns: {x: true}\n", "column name True is not a string"),
        ("m.yaml", "markers: [0]\n", "marker 0"),
    ],
)
def test_bad_column_map_files(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InvalidValueError, match=message):
        read_column_map(path)


def test_missing_column_map_file(tmp_path):
    with pytest.raises(ModcalError, match="cannot read column-mapping file"):
        read_column_map(tmp_path / "nope.yaml")


def test_errors_from_a_path_name_the_file(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("j1,x,y,z,roll,pitch\n0,0,0,0,0,0\n")
    with pytest.raises(InvalidValueError, match=r"bad.csv: measurement header has only part"):
        read_csv(path)


# --- the set itself: new fields, point keys, transformed, round trips -----------------------------------


def test_marker_column_and_sigma_round_trip_exactly(tmp_path):
    n = 5
    rotations = rpy_to_matrix(random_rpy(n))
    data = MeasurementSet(
        ("j1", "j2"),
        rng.normal(size=(n, 2)),
        rng.normal(size=(n, 3)),
        rotations,
        ("a", "b", "a", "b", "a"),
        ("1", "1", "2", "tip,left", "1"),
        rng.uniform(1e-4, 1e-3, size=(n, 3)),
    )
    path = tmp_path / "d.csv"
    write_csv(path, data)
    assert (
        path.read_text().splitlines()[0]
        == "j1,j2,frame,marker,x,y,z,qx,qy,qz,qw,sigma_x,sigma_y,sigma_z"
    )
    back = read_csv(path)
    assert back.frames == data.frames and back.markers == data.markers
    assert np.array_equal(back.joint_values, data.joint_values)
    assert np.array_equal(back.positions, data.positions)
    assert np.array_equal(back.position_sigma, data.position_sigma)
    assert np.allclose(back.rotations, data.rotations, atol=1e-15)
    plain = MeasurementSet(("j1",), [[0.1 + 0.2]], [[1 / 3, 2 / 3, 1e-17]])
    write_csv(path, plain)
    again = read_csv(path)
    assert np.array_equal(again.positions, plain.positions) and np.array_equal(
        again.joint_values, [[0.1 + 0.2]]
    )
    assert again.markers == () and again.position_sigma is None


def test_write_csv_refuses_reserved_joint_names(tmp_path):
    with pytest.raises(InvalidValueError, match=r"joint name\(s\) \['sigma', 'x2'\] are reserved"):
        write_csv(
            tmp_path / "d.csv", MeasurementSet(("sigma", "j", "x2"), [[0, 0, 0]], [[0, 0, 0]])
        )


def test_new_fields_are_validated():
    p = [[0, 0, 0], [1, 1, 1]]
    with pytest.raises(InvalidValueError, match="1 marker labels for 2 measurements"):
        MeasurementSet(("a",), [[0], [1]], p, markers=("1",))
    with pytest.raises(InvalidValueError, match="marker label ''"):
        MeasurementSet(("a",), [[0], [1]], p, markers=("1", ""))
    with pytest.raises(
        InvalidValueError, match=r"position sigma has shape \(2,\); expected \(2, 3\)"
    ):
        MeasurementSet(("a",), [[0], [1]], p, position_sigma=[1, 1])
    with pytest.raises(InvalidValueError, match=r"position sigma of row 2 is \[0.1, 0.0, 0.1\] m"):
        MeasurementSet(("a",), [[0], [1]], p, position_sigma=[[0.1] * 3, [0.1, 0.0, 0.1]])
    with pytest.raises(InvalidValueError, match="finite and > 0"):
        MeasurementSet(("a",), [[0], [1]], p, position_sigma=[[0.1] * 3, [0.1, np.nan, 0.1]])


def test_subset_and_as_measure_carry_markers_and_sigma():
    sigma = [[1e-3] * 3, [2e-3] * 3, [3e-3] * 3]
    data = MeasurementSet(
        ("a",),
        [[0], [1], [2]],
        np.eye(3),
        rpy_to_matrix(random_rpy(3)),
        ("f", "g", "f"),
        ("m1", "m2", "m3"),
        sigma,
    )
    part = data.subset([2, 0])
    assert part.markers == ("m3", "m1") and part.frames == ("f", "f")
    assert np.array_equal(part.position_sigma, [[3e-3] * 3, [1e-3] * 3])
    assert np.array_equal(part.rotations, data.rotations[[2, 0]])
    points = data.as_measure("position")
    assert (
        points.measure == "position"
        and points.markers == data.markers
        and points.frames == data.frames
    )
    assert np.array_equal(points.position_sigma, data.position_sigma)
    assert data.as_measure("pose") is data


def test_point_keys():
    plain = MeasurementSet(("a",), np.zeros((3, 1)), np.zeros((3, 3)))
    keys, index = plain.point_keys(["tool0"])
    assert keys == ("tool0",) and list(index) == [0, 0, 0]
    framed = MeasurementSet(("a",), np.zeros((4, 1)), np.zeros((4, 3)), frames=("b", "a", "b", "a"))
    keys, index = framed.point_keys(["a", "b"])
    assert keys == ("b", "a") and list(index) == [0, 1, 0, 1]
    marked = MeasurementSet(
        ("a",), np.zeros((4, 1)), np.zeros((4, 3)), markers=("2", "1", "2", "3")
    )
    keys, index = marked.point_keys(["hand"])
    assert keys == ("hand:2", "hand:1", "hand:3") and list(index) == [0, 1, 0, 2]
    with pytest.raises(InvalidValueError, match="several frames"):
        marked.point_keys(["hand", "head"])


def test_transformed_re_expresses_in_a_far_frame():
    n = 4
    data = MeasurementSet(
        ("a",),
        np.zeros((n, 1)),
        rng.normal(size=(n, 3)),
        rpy_to_matrix(random_rpy(n)),
        markers=("1", "2", "1", "2"),
        position_sigma=[[1e-3] * 3, [1e-3, 2e-3, 3e-3]] * 2,
    )
    T = pin.SE3(rpy_to_matrix([0.0, 0.0, np.pi / 2]), np.array([20.0, -30.0, 5.0])).homogeneous
    far = data.transformed(T)
    assert np.allclose(far.transforms, T @ data.transforms, atol=1e-13)
    assert far.markers == data.markers
    assert np.array_equal(far.position_sigma[0], [1e-3] * 3)  # isotropic: exact
    assert np.allclose(far.position_sigma[1], [2e-3, 1e-3, 3e-3])  # yaw 90 deg swaps x and y
    back = far.transformed(np.linalg.inv(T))
    assert np.allclose(back.positions, data.positions, atol=1e-13)
    assert np.allclose(back.rotations, data.rotations, atol=1e-13)
    positions_only = data.as_measure("position").transformed(T)
    assert positions_only.rotations is None
    with pytest.raises(InvalidValueError, match="not rigid"):
        data.transformed(np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(InvalidValueError, match=r"shape \(3, 3\)"):
        data.transformed(np.eye(3))


def test_csv_options_are_a_checked_value():
    text = "j1,x,y,z\n10,100,200,300\n"
    options = CsvOptions.from_mapping({"position_unit": "mm", "revolute_unit": "deg"})
    data = read_csv(io.StringIO(text), options)
    assert np.allclose(data.positions, [[0.1, 0.2, 0.3]], rtol=1e-15, atol=0.0)
    assert np.allclose(data.joint_values, [[np.radians(10.0)]], rtol=1e-15, atol=0.0)
    with pytest.raises(InvalidValueError, match=r"\['colour'\]; allowed: \['length_unit'"):
        CsvOptions.from_mapping({"length_unit": "mm", "colour": "red"})
    with pytest.raises(InvalidValueError, match="position unit 'inch'; allowed"):
        CsvOptions(position_unit="inch")
    with pytest.raises(InvalidValueError, match="must be a CsvOptions; got a dict"):
        read_csv(io.StringIO(text), {"length_unit": "mm"})
