"""A contact calibration's report page and ROS outputs on the command line: the page carries the
report's numbers (parsed back), renders in Chromium without a script error, `modcal report` makes
the same page; the UR kinematics file and the xacro overlay rebuild the calibrated robot;
--in-device-frame needs tracker rows."""

from __future__ import annotations

import html
import json
import re
import subprocess

import numpy as np
import pinocchio as pin
import pytest
from test_mixed import merged
from test_report_page import external_references, needs_chromium
from test_ros_xacro import UR_XACRO, assert_same_fk

from modcal_pin.cli import main
from modcal_pin.output.calibration import load_calibration
from modcal_pin.ros.ur_kinematics import read_ur_kinematics
from modcal_pin.ros.xacro_input import expand_xacro
from modcal_pin.ros.xacro_overlay import read_xacro_overlay
from modcal_pin.view import chromium
from modcal_pin.view.report_contacts import GAUGE

NOISE = ["--noise-mm", "0.02", "--noise-mrad", "0.1", "--seed", "3"]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """A UR5e-style xacro calibrated from simulated flush contacts on 3 planes, held-out touches
    given, with the page and both ROS outputs written."""
    folder = tmp_path_factory.mktemp("contact_page")
    robot = [str(UR_XACRO), "ur_type:=ur5e", "--tool", "tool0"]
    assert main(["simulate", *robot, "--contacts", "flush", "--targets", "3", "--poses", "30",
                 "--validation-poses", "10", "--validation-out", str(folder / "held.csv"),
                 "-o", str(folder / "touches.csv"), *NOISE]) == 0  # fmt: skip
    outputs = {
        "-o": "calibrated.urdf",
        "--report": "report.json",
        "--html": "page.html",
        "--ur-kinematics": "kinematics.yaml",
        "--xacro-overlay": "overlay.yaml",
    }
    argv = [
        "calibrate",
        *robot,
        str(folder / "touches.csv"),
        "--validate",
        str(folder / "held.csv"),
    ]
    for flag, name in outputs.items():
        argv += [flag, str(folder / name)]
    assert main(argv) == 0
    return folder, json.loads((folder / "report.json").read_text())


def _rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def test_the_rows_reproduce_the_reported_figures(calibrated):
    """Each touch's residual before and after, calibration and held out, gives the report's RMS
    figures (the fit's own residuals on its rows)."""
    _, report = calibrated
    contacts = report["calibration"]["contacts"]
    for moment, when in (("after", ""), ("before", "_before")):
        for section, figures in (
            ("calibration", {k: v[moment] for k, v in contacts.items()}),
            ("validation", report["validation"][moment]["contacts"]),
        ):
            part = report["rows"][section]["flush"]
            assert part["n"] == len(part[f"distance{when}_m"]) == len(part["joint_values"])
            assert abs(_rms(part[f"distance{when}_m"]) - figures["flush"]["rms_m"]) < 1e-12
            assert abs(_rms(part[f"tilt{when}_rad"]) - figures["flush"]["rms_rad"]) < 1e-12
    assert contacts["flush"]["before"]["rms_m"] > 10 * contacts["flush"]["after"]["rms_m"]
    assert report["rows"]["calibration"]["flush"]["n"] == 90  # 30 touches of each plane
    assert report["rows"]["validation"]["flush"]["n"] == 30
    changed = {c["joint"] for c in report["origin_changes"]}
    assert changed == set(report["calibrated_origins"])
    assert all(c["translation_std_m"] > 0 for c in report["origin_changes"])
    assert all(r["std"] is not None and r["std"] > 0 for r in report["ik_structure"])


def _table(page: str, css: str) -> list[list[str]]:
    """The data rows of the page's table of class ``css``, as the cells' text."""
    table = re.search(rf'<table class="{css}">(.*?)</table>', page, re.S)
    assert table, css
    rows = re.findall(r"<tr[^>]*>(.*?)</tr>", table.group(1), re.S)
    cells = [[html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", r, re.S)] for r in rows]
    return [c for c in cells if c]


def _value(text: str, unit: str) -> float:
    number, found = text.split()
    assert found == unit, text
    return float(number)


def _assert_std(text: str, std: float, alone: bool, unit: str) -> None:
    """A std cell shows the report's std (3 significant digits, mm or mrad), marked when the
    contacts do not see the quantity alone."""
    marked = text.endswith(GAUGE)
    assert marked == (not alone), text
    shown = _value(text.removesuffix(GAUGE), unit)
    assert abs(shown - std * 1e3) <= 5e-3 * std * 1e3, (text, std)


def test_the_page_shows_the_reports_numbers(calibrated):
    folder, report = calibrated
    page = (folder / "page.html").read_text()
    rows = _table(page, "contact-errors")
    stages = report["calibration"]["contacts"]["flush"]
    expected = [
        ("calibration", stages["before"]),
        ("calibration", stages["after"]),
        ("held-out", report["validation"]["before"]["contacts"]["flush"]),
        ("held-out", report["validation"]["after"]["contacts"]["flush"]),
    ]
    assert [r[1] for r in rows] == [e[0] for e in expected]
    for row, (_, figures) in zip(rows, expected):
        assert abs(_value(row[4], "mm") - figures["rms_m"] * 1e3) <= 5e-5
        assert abs(_value(row[5], "mrad") - figures["rms_rad"] * 1e3) <= 5e-5
    planes = _table(page, "planes")
    assert [p[0] for p in planes] == list(report["registration"]["planes"])
    for row in planes:
        plane = report["registration"]["planes"][row[0]]
        normal = [float(v) for v in row[1].split(",")]
        assert np.abs(np.array(normal) - plane["normal"]).max() <= 5e-7
        seen = plane["identifiable"]
        for text, std, alone in zip(row[2].split("; "), plane["std"]["tilt_rad"], seen["tilt_rad"]):
            _assert_std(text, std, alone, "mrad")
        assert abs(_value(row[3], "mm") - plane["offset_m"] * 1e3) <= 5e-5
        _assert_std(row[4], plane["std"]["offset_m"], seen["offset_m"], "mm")
        assert not seen["offset_m"] and all(seen["tilt_rad"])  # flush: height against tool length
        assert int(row[5]) == report["rows"]["calibration"]["flush"]["target"].count(row[0])
    [tip] = _table(page, "markers")
    marker = report["registration"]["markers"][tip[0]]
    shown = np.array([_value(v, "mm") for v in tip[1:4]])
    assert np.abs(shown - np.array(marker["xyz"]) * 1e3).max() < 1e-4
    for text, std, alone in zip(tip[4:], marker["std_m"], marker["identifiable"]):
        _assert_std(text, std, alone, "mm")
    parameters = _table(page, "parameters")
    assert [p[0] for p in parameters] == [p["name"] for p in report["parameters"]]
    for row, p in zip(parameters, report["parameters"]):
        assert abs(_value(row[1], "mm" if p["unit"] == "m" else "mrad") - p["value"] * 1e3) <= 5e-5
        assert row[4] == ("yes" if p["identifiable"] else "no")
    shown = html.unescape(page.split('<section id="view">')[0])
    assert all(text in shown for text in report["unidentifiable"])
    for key in ("residuals-by-touch-flush", "histograms-flush", "against-joints-flush"):
        figure = re.search(rf'<figure id="{key}">.*?</figure>', page, re.S)
        assert figure and "<svg" in figure.group(0), key
    by_touch = re.search(r'<figure id="residuals-by-touch-flush">.*?</figure>', page, re.S)
    assert by_touch and by_touch.group(0).count("before (nominal)") == 4  # fitted, held out x 2
    assert "<svg" in re.search(r'<figure id="origin-changes">.*?</figure>', page, re.S).group(0)
    assert 'class="view"' in page and "srcdoc=" in page and external_references(page) == []


def test_report_command_makes_the_same_page(calibrated, tmp_path, capsys):
    folder, _ = calibrated
    code, out, err = run(capsys, "report", folder / "report.json", "-o", tmp_path / "again.html")
    assert code == 0 and "4 figures" in out, err
    again, first = (tmp_path / "again.html").read_text(), (folder / "page.html").read_text()
    assert again.split('<section id="view">')[0] == first.split('<section id="view">')[0]
    broken = json.loads((folder / "report.json").read_text())
    del broken["calibration"]["contacts"]["flush"]["after"]
    (tmp_path / "broken.json").write_text(json.dumps(broken))
    code, _, err = run(capsys, "report", tmp_path / "broken.json", "-o", tmp_path / "b.html")
    assert code == 1 and "calibration.contacts.flush.after.rms_m" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "b.html").exists()


def test_the_ros_outputs_rebuild_the_calibrated_robot(calibrated):
    folder, report = calibrated
    calibrated_urdf = (folder / "calibrated.urdf").read_text()
    regenerated = expand_xacro(
        UR_XACRO, {"ur_type": "ur5e", "kinematics_params": str(folder / "kinematics.yaml")}
    )
    assert_same_fk(calibrated_urdf, regenerated, n=10, skip=("tool0",))
    _, digest = read_ur_kinematics(folder / "kinematics.yaml")
    assert (
        digest == report["ur_kinematics"]["hash"] == load_calibration(folder / "report.json").hash
    )
    overlay = read_xacro_overlay(folder / "overlay.yaml")
    from_report = load_calibration(folder / "report.json")
    assert set(from_report.origins) <= set(overlay.origins)
    for joint, origin in from_report.origins.items():
        assert np.abs(overlay.origins[joint] - origin).max() < 1e-12, joint
    assert len(report["ik_structure"]) == 8


@needs_chromium
@pytest.mark.slow
def test_chromium_renders_the_page_without_a_script_error(calibrated, tmp_path):
    folder, _ = calibrated
    probe = tmp_path / "probe.html"  # the check can fail: a page whose script throws
    probe.write_text("<html><body><script>no_such_function();</script></body></html>")
    assert _script_errors(probe, tmp_path) != []
    assert _script_errors(folder / "page.html", tmp_path) == []


def _script_errors(page, tmp_path) -> list[str]:
    """The uncaught script errors headless Chromium logs while it screenshots ``page``."""
    png = tmp_path / f"{page.stem}.png"
    command = chromium.screenshot_command(
        chromium.find_chromium(), page.as_uri(), str(png), str(tmp_path / page.stem), 1200, 4000
    )
    command.insert(1, "--enable-logging=stderr")
    done = subprocess.run(command, capture_output=True, timeout=120, check=False)
    assert png.read_bytes().startswith(b"\x89PNG")
    lines = done.stderr.decode("utf-8", "replace").splitlines()
    return [line for line in lines if "CONSOLE" in line and "Uncaught" in line]


def test_in_device_frame_needs_tracker_rows(tmp_path, capsys):
    robot = ["ur10", "--tool", "tool0"]
    touches, tracker, both = tmp_path / "c.csv", tmp_path / "t.csv", tmp_path / "both.csv"
    assert main(["simulate", *robot, "--contacts", "flush", "--targets", "2", "--poses", "20",
                 "--marker", "0.01,0,0.08", "-o", str(touches), *NOISE]) == 0  # fmt: skip
    code, _, err = run(
        capsys, "calibrate", *robot, touches, "--in-device-frame", "-o", tmp_path / "x.urdf"
    )
    assert code == 1 and "has no device frame" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.urdf").exists()
    code, _, err = run(
        capsys, "calibrate", *robot, touches, "--keep-structure", "-o", tmp_path / "x.urdf"
    )
    assert code == 1 and "--keep-structure" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.urdf").exists()
    assert main(["simulate", *robot, "--poses", "30", "-o", str(tracker), *NOISE,
                 "--device-frame", "0.5,-0.2,0.1,0,0,0.3"]) == 0  # fmt: skip
    merged(tracker, touches, both)
    out, report = tmp_path / "cell.urdf", tmp_path / "r.json"
    page = tmp_path / "page.html"
    code, _, err = run(capsys, "calibrate", *robot, both, "--in-device-frame", "cell",
                       "-o", out, "--report", report, "--html", page)  # fmt: skip
    assert code == 0, err
    tracker = json.loads(report.read_text())["calibration"]["tracker"]
    rows = _table(page.read_text(), "tracker-errors")
    assert [r[1] for r in rows] == ["nominal, registered", "calibrated"]
    for row, stage in zip(rows, ("before", "after")):
        assert int(row[2]) == tracker[stage]["n"]
        assert abs(_value(row[3], "mm") - tracker[stage]["rms_position_m"] * 1e3) <= 5e-5
    device = np.array(json.loads(report.read_text())["registration"]["tracker"]["base"]["matrix"])
    drawn = pin.SE3(pin.rpy.rpyToMatrix(0, 0, 0.3), np.array([0.5, -0.2, 0.1]))
    assert np.abs(device - drawn.inverse().homogeneous).max() < 5e-3  # as simulate drew it
    model = pin.buildModelFromXML(out.read_text())
    data = model.createData()
    q = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q)
    cell = data.oMf[model.getFrameId("base_link")].homogeneous
    assert np.abs(cell - device).max() < 1e-9  # the robot's base where the tracker saw it


def test_a_fixed_point_calibrations_page_shows_its_points(tmp_path, capsys):
    robot = ["ur10", "--tool", "tool0"]
    touches, report, page = tmp_path / "p.csv", tmp_path / "r.json", tmp_path / "page.html"
    assert main(["simulate", *robot, "--contacts", "point", "--targets", "2", "--poses", "12",
                 "-o", str(touches), *NOISE]) == 0  # fmt: skip
    code, _, err = run(capsys, "calibrate", *robot, touches, "--report", report, "--html", page)
    assert code == 0, err
    found, text = json.loads(report.read_text()), page.read_text()
    points = _table(text, "points")
    assert [p[0] for p in points] == list(found["registration"]["points"])
    for row in points:
        xyz = np.array(found["registration"]["points"][row[0]]["xyz"]) * 1e3
        assert np.abs(np.array([_value(v, "mm") for v in row[1:4]]) - xyz).max() <= 5e-5
        point = found["registration"]["points"][row[0]]
        assert all(point["identifiable"])  # touched from several orientations: seen alone
        for cell, std in zip(row[4:7], point["std_m"]):
            _assert_std(cell, std, True, "mm")
    [before, after] = _table(text, "contact-errors")
    figures = found["calibration"]["contacts"]["point"]
    assert abs(_value(after[4], "mm") - figures["after"]["rms_m"] * 1e3) <= 5e-5
    assert before[5] == after[5] == ""  # no tilts
    part = found["rows"]["calibration"]["point"]
    assert abs(_rms(part["point_m"]) - figures["after"]["rms_m"]) < 1e-12
    assert '<figure id="histograms-point">' in text


@pytest.mark.parametrize("dof", [1, 2, 3])
def test_the_noise_curve_is_the_density_of_a_residual_length(dof):
    from modcal_pin.view.plots import chi_density

    rng = np.random.default_rng(dof)
    sigma = 0.02
    lengths = np.linalg.norm(rng.normal(0, sigma, (200_000, dof)), axis=1)
    counts, edges = np.histogram(lengths, bins=40, range=(0, 5 * sigma), density=True)
    middle = (edges[1:] + edges[:-1]) / 2
    assert np.abs(counts - chi_density(middle, sigma, dof)).max() < 0.03 * counts.max()
