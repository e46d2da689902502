"""The command line with data in a device frame: registration estimated, reported, and kept out of
the URDF."""

import json

import numpy as np
import pytest
import yaml

from modcal_pin.cli import main
from modcal_pin.measurements.measurement_files import read_csv
from modcal_pin.robot.loading import from_urdf_file

DEVICE = "0.3,-0.2,0.35,0.4,-0.2,2.9"  # where the tracker stands in the robot's root frame (m, rad)


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def tracker(tmp_path_factory):
    """The same simulated UR10 position data, recorded in the root frame and by a tracker
    elsewhere."""
    folder = tmp_path_factory.mktemp("tracker")
    for name, extra in (("root", []), ("device", ["--device-frame", DEVICE])):
        code = main(
            [
                "simulate",
                "ur10",
                "--tool",
                "tool0",
                "--poses",
                "60",
                "--seed",
                "4",
                "--measure",
                "position",
                "-o",
                str(folder / f"{name}.csv"),
                "--validation-poses",
                "40",
                "--validation-out",
                str(folder / f"{name}_valid.csv"),
                "--truth-out",
                str(folder / f"{name}.urdf"),
                *extra,
            ]
        )
        assert code == 0
    return folder


def test_a_tracker_anywhere_gives_the_same_urdf(tracker, tmp_path, capsys):
    outputs = {}
    for name in ("root", "device"):
        code, out, err = run(
            capsys,
            "calibrate",
            "ur10",
            tracker / f"{name}.csv",
            "--tool",
            "tool0",
            "--validate",
            tracker / f"{name}_valid.csv",
            "-o",
            tmp_path / f"{name}.urdf",
            "--report",
            tmp_path / f"{name}.json",
            "--overlay",
            tmp_path / f"{name}.yaml",
        )
        assert code == 0 and "registration (kept out of the URDF)" in out, err
        outputs[name] = from_urdf_file(tmp_path / f"{name}.urdf", ["tool0"])
    q = np.random.default_rng(0).uniform(-3, 3, (50, 6))
    gap = np.linalg.norm(
        outputs["root"].frame_placements(q)[:, :3, 3]
        - outputs["device"].frame_placements(q)[:, :3, 3],
        axis=1,
    )
    assert gap.max() < 1e-6
    report = json.loads((tmp_path / "device.json").read_text())
    assert report["registration"]["estimated"] == {"base": True, "markers": True}
    assert set(report["registration"]["markers"]) == {"tool0"}
    assert np.array(report["registration"]["base"]["matrix"]).shape == (4, 4)
    assert (
        report["calibration"]["raw"]["rms_position_m"]
        > 0.1
        > report["calibration"]["before"]["rms_position_m"]
    )
    assert report["validation"]["after"]["rms_position_m"] < 2e-4
    assert report["uncertainty"]["position_std_m"]["tool0"]["max_m"] < 1e-4
    overlay = yaml.safe_load((tmp_path / "device.yaml").read_text())
    assert set(overlay["registration"]) == {"device_frame", "markers"}


def test_evaluate_through_a_registration_and_with_a_fitted_one(tracker, tmp_path, capsys):
    code, _, _ = run(
        capsys,
        "calibrate",
        "ur10",
        tracker / "device.csv",
        "--tool",
        "tool0",
        "--validate",
        tracker / "device_valid.csv",
        "-o",
        tmp_path / "c.urdf",
        "--report",
        tmp_path / "r.json",
    )
    report = json.loads((tmp_path / "r.json").read_text())
    code, out, _ = run(
        capsys,
        "evaluate",
        tmp_path / "c.urdf",
        tracker / "device_valid.csv",
        "--tool",
        "tool0",
        "--registration",
        tmp_path / "r.json",
        "--json",
    )
    assert code == 0
    assert json.loads(out)["rms_position_m"] == pytest.approx(
        report["validation"]["after"]["rms_position_m"], rel=1e-9
    )
    code, out, _ = run(
        capsys,
        "evaluate",
        tmp_path / "c.urdf",
        tracker / "device_valid.csv",
        "--tool",
        "tool0",
        "--json",
    )
    assert code == 0 and json.loads(out)["rms_position_m"] > 0.1  # the raw device frame
    code, out, _ = run(
        capsys,
        "evaluate",
        tmp_path / "c.urdf",
        tracker / "device_valid.csv",
        "--tool",
        "tool0",
        "--fit-registration",
        "--json",
    )
    assert code == 0 and json.loads(out)["rms_position_m"] < 2e-4
    code, _, err = run(
        capsys,
        "evaluate",
        "ur10",
        tracker / "device_valid.csv",
        "--tool",
        "tool0",
        "--registration",
        tracker / "device.csv",
    )
    assert code == 1 and "not a modcal calibrate report" in err and err.count("\n") == 1


def test_the_urdf_in_the_device_frame_on_request(tracker, tmp_path, capsys):
    code, _, _ = run(
        capsys,
        "calibrate",
        "ur10",
        tracker / "device.csv",
        "--tool",
        "tool0",
        "--in-device-frame",
        "-o",
        tmp_path / "cell.urdf",
        "--report",
        tmp_path / "r.json",
    )
    assert code == 0
    text = (tmp_path / "cell.urdf").read_text()
    assert '<link name="device"/>' in text and 'name="device_to_' in text
    cell = from_urdf_file(tmp_path / "cell.urdf", ["tool0"])
    report = json.loads((tmp_path / "r.json").read_text())
    G = np.array(report["registration"]["base"]["matrix"])
    marker = np.array(report["registration"]["markers"]["tool0"]["matrix"])
    data = read_csv(tracker / "device.csv")
    predicted = cell.frame_placements(data.values_for(cell.joints)) @ marker
    assert np.sqrt(np.mean(np.sum((predicted[:, :3, 3] - data.positions) ** 2, axis=1))) < 1e-4
    code, _, _ = run(
        capsys,
        "calibrate",
        "ur10",
        tracker / "device.csv",
        "--tool",
        "tool0",
        "-o",
        tmp_path / "plain.urdf",
    )
    plain = from_urdf_file(tmp_path / "plain.urdf", ["tool0"])
    q = data.values_for(cell.joints)
    assert np.allclose(cell.frame_placements(q), G @ plain.frame_placements(q), atol=1e-12)
    code, _, err = run(
        capsys,
        "calibrate",
        "ur10",
        tracker / "device.csv",
        "--tool",
        "tool0",
        "--in-device-frame",
        "base_link",
        "-o",
        tmp_path / "bad.urdf",
    )
    assert (
        code == 1
        and "already has a link or joint named 'base_link'" in err
        and not (tmp_path / "bad.urdf").exists()
    )


def test_a_tracker_export_read_through_a_column_map(tracker, tmp_path, capsys):
    data = read_csv(tracker / "device.csv")
    names = {
        "shoulder_pan_joint": "J1",
        "shoulder_lift_joint": "J2",
        "elbow_joint": "J3",
        "wrist_1_joint": "J4",
        "wrist_2_joint": "J5",
        "wrist_3_joint": "J6",
    }
    lines = ["J1,J2,J3,J4,J5,J6,X [mm],Y [mm],Z [mm]"]
    for q, p in zip(data.joint_values, data.positions):
        lines.append(
            ",".join([repr(float(np.degrees(v))) for v in q] + [repr(float(v * 1e3)) for v in p])
        )
    (tmp_path / "export.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "map.yaml").write_text(
        yaml.safe_dump(
            {
                "columns": {**names, "x": "X [mm]", "y": "Y [mm]", "z": "Z [mm]"},
                "length_unit": "mm",
                "angle_unit": "deg",
            }
        )
    )
    for source, extra in (
        (tracker / "device.csv", []),
        (tmp_path / "export.csv", ["--columns", tmp_path / "map.yaml"]),
    ):
        code, out, err = run(
            capsys,
            "calibrate",
            "ur10",
            source,
            "--tool",
            "tool0",
            "--report",
            tmp_path / "r.json",
            *extra,
        )
        assert code == 0, err
        after = json.loads((tmp_path / "r.json").read_text())["calibration"]["after"][
            "rms_position_m"
        ]
        if not extra:
            reference = after
    assert after == pytest.approx(reference, rel=1e-6)


def test_view_through_a_registration(tracker, tmp_path, capsys):
    code, _, _ = run(
        capsys,
        "calibrate",
        "ur10",
        tracker / "device.csv",
        "--tool",
        "tool0",
        "-o",
        tmp_path / "c.urdf",
        "--report",
        tmp_path / "r.json",
    )
    code, out, err = run(
        capsys,
        "view",
        "ur10",
        "--tool",
        "tool0",
        "--calibrated",
        tmp_path / "c.urdf",
        "--data",
        tracker / "device.csv",
        "--registration",
        tmp_path / "r.json",
        "--html",
        tmp_path / "v.html",
    )
    assert code == 0, err
    largest = float(out.split("(max ")[1].split(" mm")[0])
    assert largest < 0.5  # residuals of the calibrated robot, not the device frame's metres
