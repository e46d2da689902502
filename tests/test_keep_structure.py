"""--keep-structure: the nominal axis relations held exactly, at the constrained optimum of the
calibration's cost, and what it costs on held-out data when the robot has the structure or not."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_ros_xacro import UR_XACRO

from modcal_pin.cli import main
from modcal_pin.engine.error_geometry import ErrorParameters, apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.loading import from_urdf_file
from modcal_pin.ros.ik_structure import (
    axis_relations,
    nominal_relations,
    relation_gradient,
    robot_covariance,
)
from modcal_pin.ros.keep_structure import hold_relations, keep_structure
from modcal_pin.ros.xacro_input import load_xacro

NOISE_M, NOISE_RAD = 5e-5, 1e-4


@pytest.fixture(scope="module")
def ur10e():
    return load_xacro(UR_XACRO, ["tool0"], {"ur_type": "ur10e"})


def cost(model, data) -> float:
    """The weighted least-squares cost of a model on pose data (the noise levels above)."""
    stats = evaluate(model, data, "pose")
    return len(data) * (
        (stats.rms_position_m / NOISE_M) ** 2 + (stats.rms_orientation_rad / NOISE_RAD) ** 2
    )


def calibrated(model, structured: bool, seed: int = 5):
    rng = np.random.default_rng(seed)
    layout = error_layout(model, offsets=False, tool=True)
    truth = apply_errors(model, random_errors(layout, rng, 1e-3, 1e-3, 0.0))
    if structured:  # the true robot has the structure: its errors moved to the nearest that keep it
        truth = hold_relations(
            truth, nominal_relations(model), layout, np.eye(layout.size)
        ).calibrated
    data = simulate_measurements(
        truth, random_configurations(model, 60, rng), rng, "pose", NOISE_M, NOISE_RAD
    )
    held_out = simulate_measurements(
        truth, random_configurations(model, 100, rng), rng, "pose", NOISE_M, NOISE_RAD
    )
    result = identify(
        Problem(model, data, layout, known_base=True, known_marker=True),
        IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD),
    )
    return truth, data, held_out, result


@pytest.mark.parametrize("structured", [True, False])
def test_kept_relations_hold_at_the_constrained_optimum(ur10e, structured):
    truth, data, held_out, result = calibrated(ur10e, structured)
    kept = keep_structure(result)
    assert kept.relations == 8 and kept.steps <= 4
    assert max(abs(r.calibrated) for r in axis_relations(ur10e, kept.calibrated)) < 1e-12
    if structured:
        assert max(abs(r.calibrated) for r in axis_relations(ur10e, truth)) < 1e-12
    # no move along the relations' manifold (tangent in the identifiable subspace) lowers the cost
    covariance = robot_covariance(result)
    J = relation_gradient(kept.calibrated, nominal_relations(ur10e), result.fit.layout, smooth=True)
    tangent = covariance - covariance @ J.T @ np.linalg.pinv(J @ covariance @ J.T) @ J @ covariance
    here = cost(kept.calibrated, data)
    for u in np.random.default_rng(0).normal(size=(3, result.fit.layout.size)):
        v = tangent @ u
        v *= 2e-5 / np.abs(v).max()
        up, down = (
            cost(apply_errors(kept.calibrated, ErrorParameters(result.fit.layout, s * v)), data)
            for s in (1, -1)
        )
        assert abs(up - down) / 2 < 0.05 * ((up + down) / 2 - here), (up - here, down - here)
    # the chi-square predicts the cost increase; it is near its 10 degrees of freedom only when the
    # robot has the structure, and then keeping it costs nothing held out
    assert (
        abs((cost(kept.calibrated, data) - cost(result.fit.calibrated, data)) / kept.chi_square - 1)
        < 0.05
    )
    free, ours = (
        evaluate(m, held_out, "pose").rms_position_m
        for m in (result.fit.calibrated, kept.calibrated)
    )
    if structured:
        assert kept.chi_square < 30 and ours <= free
    else:
        assert kept.chi_square > 1000 and ours > 5 * free


def test_calibrate_keep_structure_writes_the_kept_robot(ur10e, tmp_path, capsys):
    xacro = [str(UR_XACRO), "ur_type:=ur10e"]
    assert (
        main(
            [
                "simulate",
                *xacro,
                "--tool",
                "tool0",
                "--poses",
                "50",
                "--validation-poses",
                "50",
                "--validation-out",
                str(tmp_path / "v.csv"),
                "-o",
                str(tmp_path / "d.csv"),
            ]
        )
        == 0
    )
    code = main(
        [
            "calibrate",
            *xacro,
            str(tmp_path / "d.csv"),
            "--tool",
            "tool0",
            "--validate",
            str(tmp_path / "v.csv"),
            "--keep-structure",
            "-o",
            str(tmp_path / "c.urdf"),
            "--report",
            str(tmp_path / "r.json"),
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0 and "kept 8 nominal axis relations" in out and "validation" in out, err
    report = json.loads((tmp_path / "r.json").read_text())
    section = report["keep_structure"]
    assert section["relations"] == 8 and set(section["validation"]) == {"free", "kept"}
    assert report["calibration"]["after"] == section["calibration"]["kept"]
    assert all(abs(r["after"]) < 1e-9 for r in report["ik_structure"])
    written = from_urdf_file(tmp_path / "c.urdf", ["tool0"])
    assert max(abs(r.calibrated) for r in axis_relations(ur10e, written)) < 1e-12
