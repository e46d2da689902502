"""The view of a calibration with joint compliances: its predictions are made at the joint values
gravity bent (what the calibrated robot predicts from), its ghost sags at the configuration drawn
by the exaggerated deflection, the legend and the command line say by how much, bad options are
clear errors; and the report page's compliance section."""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest
from conftest import arm, perturbed
from test_compliance import pinocchio_torques

from modcal_pin.cli import main
from modcal_pin.engine.compliance import JointCompliances
from modcal_pin.engine.error_model import compliance_blocks, error_layout
from modcal_pin.engine.identify import Problem, identify
from modcal_pin.exceptions import InvalidValueError, UnknownNameError
from modcal_pin.measurements.joint_values import data_values
from modcal_pin.measurements.measurement_files import read_csv
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.output.report import report_dict
from modcal_pin.planning.simulate import simulate_measurements
from modcal_pin.robot.gravity import Payload
from modcal_pin.robot.spatial import rpy_to_matrix
from modcal_pin.view.geometry import part_poses
from modcal_pin.view.legend import legend_lines
from modcal_pin.view.options import ViewOptions
from modcal_pin.view.posing import exaggerated
from modcal_pin.view.report_file import check_report
from modcal_pin.view.report_page import report_page
from modcal_pin.view.scene import prepare_scene

TRUE_C = {"shoulder_lift_joint": 2e-5, "elbow_joint": 1.5e-5}
FITTED = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")  # the pan axis is vertical
COM = (0.0, 0.0, 0.1)
MASS_KG = 5.0


@pytest.fixture(scope="module")
def compliant():
    """(model, calibration result, data in a device frame with rows at 0 and 5 kg, masses)."""
    model = arm("ur10")
    truth, _ = perturbed(model, seed=3)
    rng = np.random.default_rng(4)
    readings = random_configurations(model, 40, rng)
    masses = np.where(np.arange(40) % 2, MASS_KG, 0.0)
    bent = JointCompliances(TRUE_C, "tool0").deflected(model, readings, Payload(0.0, COM), masses)
    measured = simulate_measurements(truth, bent, rng, "pose", 5e-5, 1e-4)
    device = np.eye(4)
    device[:3, :3], device[:3, 3] = rpy_to_matrix((0.1, -0.2, 0.3)), (1.5, -0.4, 0.2)
    data = replace(measured.with_joint_values(model.joints, readings), payload_kg=masses)
    data = data.transformed(device)
    layout = compliance_blocks(error_layout(model, tool=True), FITTED)
    result = identify(Problem(model, data, layout, payload=Payload(0.0, COM)))
    return model, result, data, masses


def _options(result, **kwargs) -> ViewOptions:
    return ViewOptions(
        registration=result.registration.fitted,
        compliance=result.fit.compliances,
        payload=Payload(0.0, COM),
        **kwargs,
    )


def _through_registration(result, data, values) -> np.ndarray:
    """The calibrated robot's predicted points (N, 3) at ``values``, in the robot's root frame."""
    calibrated, registration = result.fit.calibrated, result.registration.fitted
    poses = calibrated.frame_placements(values, data.frame_index_for(calibrated.frames))
    keys, point_index = data.point_keys(calibrated.frames)
    markers = registration.markers[registration.index_of(keys)[point_index]]
    return (poses @ markers)[:, :3, 3]


def test_a_compliant_calibration_predicts_at_the_bent_joint_values(compliant):
    model, result, data, _ = compliant
    assert set(result.fit.compliances.values) == set(TRUE_C)  # the pan joint cannot be seen
    scene = prepare_scene(model, result.fit.calibrated, data, _options(result))
    bent = data_values(model, result.fit.bent(data))
    expected = _through_registration(result, data, bent)
    np.testing.assert_allclose(scene.marks.predicted, expected, rtol=0, atol=1e-12)
    at_readings = _through_registration(result, data, data_values(model, data))
    assert np.max(np.linalg.norm(expected - at_readings, axis=1)) > 5e-4  # the sag matters
    # the RMS drawn is the fit's own figure (the same residuals, seen in another frame)
    assert scene.info.rms_calibrated_m == pytest.approx(
        result.statistics.after.rms_position_m, rel=1e-9
    )
    plain = prepare_scene(
        model, result.fit.calibrated, data, ViewOptions(registration=_reg(result))
    )
    assert plain.info.rms_calibrated_m > 3 * scene.info.rms_calibrated_m


def _reg(result):
    return result.registration.fitted


def _true_sag(model, result, values, mass) -> np.ndarray:
    """-c tau at ``values`` by Pinocchio alone (the payload appended as a body), per chain joint."""
    tau = pinocchio_torques(model, np.asarray(values)[None], mass, COM)[0]
    c = np.array([result.fit.compliances.values.get(j, 0.0) for j in model.joints])
    return -c * tau


@pytest.mark.parametrize("row", [6, 7])  # 0 kg and 5 kg
def test_the_ghost_sags_at_the_pose_row_by_the_exaggerated_deflection(compliant, row):
    model, result, data, masses = compliant
    calibrated = result.fit.calibrated
    scene = prepare_scene(model, calibrated, data, _options(result, pose_row=row, exaggeration=30))
    info = scene.info
    readings = data_values(model, data)[row]
    np.testing.assert_array_equal(info.configuration, readings)
    sag = _true_sag(model, result, readings, masses[row])
    assert [d.joint for d in info.deflection] == list(TRUE_C)
    for d in info.deflection:
        assert d.unit == "rad"
        assert d.value == pytest.approx(sag[model.joints.index(d.joint)], rel=1e-9, abs=1e-15)
    assert min(abs(d.value) for d in info.deflection) > 1e-5
    ghost_values = np.array(info.ghost_configuration)
    np.testing.assert_allclose(ghost_values - readings, 30 * sag, rtol=1e-9, atol=1e-15)
    ghost = exaggerated(model, calibrated, 30.0)
    np.testing.assert_allclose(
        scene.ghost_poses, part_poses(scene.parts, ghost, ghost_values, "calibrated"), atol=1e-12
    )
    unbent = np.array(part_poses(scene.parts, ghost, readings, "calibrated"))
    assert np.max(np.abs(np.array(scene.ghost_poses)[:, :3, 3] - unbent[:, :3, 3])) > 0.01
    legend = " ".join(legend_lines("ur10", info, scene.options))
    assert "sag under gravity x30" in legend
    for d in info.deflection:
        shown = re.search(rf"{d.joint} ([+-][0-9.]+) mrad", legend)
        assert shown and float(shown.group(1)) == pytest.approx(d.value * 1e3, abs=1e-4)


def test_the_automatic_exaggeration_scales_the_sag_like_the_geometry(compliant):
    model, result, data, _ = compliant
    info = prepare_scene(model, result.fit.calibrated, data, _options(result)).info
    assert info.configuration_source == "data" and info.exaggeration > 1
    sag = np.zeros(model.n_joints)
    for d in info.deflection:
        sag[model.joints.index(d.joint)] = d.value
    np.testing.assert_allclose(
        np.subtract(info.ghost_configuration, info.configuration),
        info.exaggeration * sag,
        rtol=1e-9,
        atol=1e-15,
    )


def test_without_compliances_the_ghost_stands_at_the_readings(compliant):
    model, result, data, _ = compliant
    scene = prepare_scene(
        model, result.fit.calibrated, data, ViewOptions(registration=_reg(result), pose_row=3)
    )
    assert scene.info.deflection == () and scene.info.ghost_configuration is None
    ghost = exaggerated(model, result.fit.calibrated, scene.info.exaggeration)
    expected = part_poses(scene.parts, ghost, data_values(model, data)[3], "calibrated")
    np.testing.assert_allclose(scene.ghost_poses, expected, atol=1e-12)
    assert not any("sag" in line for line in legend_lines("ur10", scene.info, scene.options))


def test_bad_compliance_options_are_clear_errors(compliant):
    model, result, data, _ = compliant
    with pytest.raises(InvalidValueError, match="compliance is a dict; give JointCompliances"):
        ViewOptions(compliance={"elbow_joint": 1e-5})
    with pytest.raises(InvalidValueError, match=r"payload is a tuple; give a Payload"):
        ViewOptions(compliance=result.fit.compliances, payload=(2.0, COM))
    with pytest.raises(InvalidValueError, match="a payload loads the compliant joints"):
        ViewOptions(payload=Payload(2.0))
    with pytest.raises(InvalidValueError, match="give the calibrated robot too"):
        prepare_scene(model, None, data, _options(result))
    stranger = ViewOptions(compliance=JointCompliances({"knee": 1e-5}, "tool0"))
    with pytest.raises(UnknownNameError, match="knee"):
        prepare_scene(model, result.fit.calibrated, None, stranger)
    elsewhere = ViewOptions(compliance=JointCompliances(TRUE_C, "no_such_frame"))
    with pytest.raises(UnknownNameError, match="no_such_frame"):
        prepare_scene(model, result.fit.calibrated, None, elsewhere)


def test_modcal_view_bends_with_the_reports_compliances(tmp_path, capsys):
    data, cal, report = (str(tmp_path / n) for n in ("d.csv", "cal.urdf", "rep.json"))
    joints = ",".join(TRUE_C)
    assert main(["simulate", "ur10", "--tool", "tool0", "--poses", "30", "-o", data, "--seed",
                 "1", "--compliance", joints, "--compliance-std", "2e-5"]) == 0  # fmt: skip
    assert main(["calibrate", "ur10", data, "--tool", "tool0", "--known-base", "--known-marker",
                 "--compliance", joints, "-o", cal, "--report", report]) == 0  # fmt: skip
    capsys.readouterr()
    view = ["view", "ur10", "--tool", "tool0", "--calibrated", cal, "--data", data]
    assert (
        main([*view, "--registration", report, "--pose", "4", "--html", str(tmp_path / "v.html")])
        == 0
    )
    out = capsys.readouterr().out
    model = arm("ur10")
    readings = data_values(model, read_csv(data))[4]
    found = json.loads(open(report).read())["compliance"]["joints"]
    tau = pinocchio_torques(model, readings[None])[0]
    for joint, c in found.items():
        shown = re.search(rf"{joint} ([+-][0-9.]+) mrad", out)
        assert shown, out
        assert float(shown.group(1)) == pytest.approx(
            -c * tau[model.joints.index(joint)] * 1e3, abs=1e-4
        )
    assert "sag under gravity x" in (tmp_path / "v.html").read_text()
    for extra, message in (
        (["--payload-kg", "2"], "--payload-kg/--payload-com load"),
        (["--compliance-file", report, "--payload-kg", "-1"], "payload mass must be 0 kg or more"),
    ):
        assert main([*view, *extra, "--html", str(tmp_path / "x.html")]) == 1
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err
    no_ghost = ["view", "ur10", "--tool", "tool0", "--data", data, "--compliance-file", report]
    assert main([*no_ghost, "--html", str(tmp_path / "x.html")]) == 1
    assert "give --calibrated too" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()


def _compliance_rows(page: str) -> dict[str, list[str]]:
    section = re.search(r'<section id="compliance">(.*?)</section>', page, re.S)
    assert section, "no compliance section"
    rows = re.findall(r"<tr[^>]*><td>([^<]*)</td>(.*?)</tr>", section.group(1))
    return {joint: re.findall(r"<td[^>]*>([^<]*)</td>", rest) for joint, rest in rows}


def test_the_report_page_shows_the_compliances_with_their_std(compliant):
    model, result, data, _ = compliant
    report = check_report(json.loads(json.dumps(report_dict(result, data=data))))
    rows = _compliance_rows(report_page(report))
    assert set(rows) == set(FITTED)
    for joint, c in result.fit.compliances.values.items():
        value, std, unit, stiffness = rows[joint]
        k = result.fit.layout.index(f"{joint}.c")
        assert float(value) == pytest.approx(c, rel=1e-3)
        assert float(std) == pytest.approx(result.fit.std[k], rel=1e-2)
        assert unit == "rad/(N m)"
        assert float(stiffness.split()[0]) == pytest.approx(1 / c, rel=1e-3)
    assert rows["shoulder_pan_joint"][0].startswith("not identified")
    del report["compliance"]
    assert 'id="compliance"' not in report_page(report)
    broken = {**report, "compliance": {"payload_frame": "tool0", "joints": {"elbow_joint": "x"}}}
    with pytest.raises(InvalidValueError, match="compliance of joint 'elbow_joint'"):
        check_report(broken)
