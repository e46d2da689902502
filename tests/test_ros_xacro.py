"""Calibrations through the real xacro: UR kinematics files and xacro overlays read back by xacro
macros of our own, compared with the calibrated URDF by Pinocchio FK at every link."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, identify
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.output.calibration import calibration_of
from modcal_pin.output.export import export_urdf
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.spatial import log6, rpy_to_matrix
from modcal_pin.ros.ur_kinematics import (
    UR_CHAIN,
    read_ur_kinematics,
    ur_kinematics,
    ur_kinematics_yaml,
)
from modcal_pin.ros.xacro_input import expand_xacro, load_xacro
from modcal_pin.ros.xacro_overlay import read_xacro_overlay, xacro_overlay_yaml
from modcal_pin.testing import assert_se3_close

DATA = Path(__file__).parent / "data" / "ros"
UR_XACRO = DATA / "ur_style" / "urdf" / "ur_style.urdf.xacro"
ARM_XACRO = DATA / "arm" / "arm.urdf.xacro"
UR_TYPES = ("ur3e", "ur5e", "ur10e", "ur16e")
# Universal Robots' published DH parameters (d1, a2, a3, d4, d5, d6) [m], from "DH Parameters for
# calculations of kinematics and dynamics" (universal-robots.com);
# alpha = (pi/2, 0, 0, pi/2, -pi/2, 0)
UR_DH = {
    "ur3e": (0.15185, -0.24355, -0.2132, 0.13105, 0.08535, 0.0921),
    "ur5e": (0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996),
    "ur10e": (0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655),
    "ur16e": (0.1807, -0.4784, -0.36, 0.17415, 0.11985, 0.11655),
}


def frames_at(urdf_text: str, q: np.ndarray) -> dict[str, np.ndarray]:
    """Every body frame (link) of a URDF at configuration q (Pinocchio), by name."""
    model = pin.buildModelFromXML(urdf_text)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return {
        f.name: data.oMf[k].homogeneous.copy()
        for k, f in enumerate(model.frames)
        if f.type == pin.BODY
    }


def assert_same_fk(urdf_a: str, urdf_b: str, n: int = 50, seed: int = 0, skip=()) -> set[str]:
    """Pinocchio FK of two URDFs agrees to 1 um / 1 urad at every link (but ``skip``) at n random
    configurations; returns the links compared."""
    model = pin.buildModelFromXML(urdf_a)
    rng = np.random.default_rng(seed)
    compared = set()
    for _ in range(n):
        q = rng.uniform(
            np.maximum(model.lowerPositionLimit, -np.pi),
            np.minimum(model.upperPositionLimit, np.pi),
        )
        a, b = frames_at(urdf_a, q), frames_at(urdf_b, q)
        assert set(a) == set(b)
        for name in a:
            if name not in skip:
                assert_se3_close(a[name], b[name], 1e-6, 1e-6, msg=name)
                compared.add(name)
    return compared


def calibrate(model, tool_block: bool, seed: int):
    """A true robot with random errors (joint offsets too), 60 simulated poses, the 6-parameter
    fit."""
    rng = np.random.default_rng(seed)
    truth_layout = error_layout(model, offsets=True, tool=tool_block)
    truth_params = random_errors(truth_layout, rng, 1e-3, 1e-3, 1e-3)
    truth = apply_errors(model, truth_params)
    data = simulate_measurements(
        truth, random_configurations(model, 60, rng), rng, "pose", 2e-5, 5e-5
    )
    layout = error_layout(model, offsets=False, tool=tool_block)
    result = identify(
        Problem(model, data, layout, known_base=True, known_marker=True),
        IdentifyOptions(noise_m=2e-5, noise_rad=5e-5),
    )
    return truth_params, result


def test_the_ur_style_macro_is_ur_dh_kinematics():
    """Our UR-style xacro with the default files gives UR's DH forward kinematics, base to tool0."""
    rng = np.random.default_rng(3)
    alpha = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
    for ur_type, (d1, a2, a3, d4, d5, d6) in UR_DH.items():
        text = expand_xacro(UR_XACRO, {"ur_type": ur_type})
        for _ in range(5):
            q = rng.uniform(-np.pi, np.pi, 6)
            T = np.eye(4)
            for qi, d, a, al in zip(q, (d1, 0, 0, d4, d5, d6), (0, a2, a3, 0, 0, 0), alpha):
                Rz, Tz, Tx, Rx = np.eye(4), np.eye(4), np.eye(4), np.eye(4)
                Rz[:3, :3] = rpy_to_matrix(np.array([0.0, 0.0, qi]))
                Rx[:3, :3] = rpy_to_matrix(np.array([al, 0.0, 0.0]))
                Tz[2, 3], Tx[0, 3] = d, a
                T = T @ Rz @ Tz @ Tx @ Rx
            frames = frames_at(text, q)
            assert_se3_close(
                np.linalg.inv(frames["base"]) @ frames["tool0"], T, 1e-12, 1e-12, msg=ur_type
            )


@pytest.mark.parametrize("ur_type", UR_TYPES)
def test_ur_kinematics_regenerated_by_xacro_is_the_calibrated_urdf(ur_type, tmp_path):
    """Errors simulated, calibrated, the UR kinematics file written, the URDF made again by xacro
    with it: FK equals the calibrated URDF's at every link, tool0 included, at 50 configurations."""
    model = load_xacro(UR_XACRO, ["tool0"], {"ur_type": ur_type})
    _, result = calibrate(model, tool_block=False, seed=UR_TYPES.index(ur_type))
    calibrated_urdf = export_urdf(model, result.fit.calibrated, result.fit.layout)
    kinematics = ur_kinematics(model, calibration_of(result))
    assert kinematics.offsets == ()
    path = tmp_path / "kinematics.yaml"
    path.write_text(ur_kinematics_yaml(kinematics, "calib_test", []))
    regenerated = expand_xacro(UR_XACRO, {"ur_type": ur_type, "kinematics_params": str(path)})
    links = assert_same_fk(calibrated_urdf, regenerated)
    assert {"tool0", "flange", "wrist_3_link", "shoulder_link", "base"} <= links and len(
        links
    ) == 13
    with pytest.raises(
        AssertionError
    ):  # the comparison can fail: the nominal URDF is another robot
        assert_same_fk(calibrated_urdf, model.source_urdf, n=1)
    origins, digest = read_ur_kinematics(path)
    assert digest == "calib_test" and set(origins) == {section for section, *_ in UR_CHAIN}


def test_a_tool_mount_error_is_kept_as_the_tcp_offset_within_3_std(tmp_path):
    """The tool mount (flange-tool0) cannot go into the six origins: it comes out as the TCP offset,
    whose identifiable components are within 3 std of the truth, and which restores tool0
    exactly."""
    model = load_xacro(UR_XACRO, ["tool0"], {"ur_type": "ur10e"})
    truth, result = calibrate(model, tool_block=True, seed=7)
    kinematics = ur_kinematics(model, calibration_of(result))
    [offset] = kinematics.offsets
    assert (offset.joint, offset.where) == ("flange-tool0", "tool")
    k, t = result.fit.layout.index("flange-tool0.dx"), truth.layout.index("flange-tool0.dx")
    estimate, std, true = (
        log6(offset.correction),
        result.fit.std[k : k + 6],
        truth.values[t : t + 6],
    )
    identifiable = result.fit.identifiable[k : k + 6]
    assert list(identifiable) == [
        True,
        True,
        False,
        True,
        True,
        False,
    ]  # dz, rz: shared with wrist_3's origin
    assert np.all(np.abs(estimate - true)[identifiable] <= 3 * std[identifiable]), (
        estimate - true
    ) / std
    assert np.all(
        np.abs(true[identifiable]) > 10 * std[identifiable]
    )  # the offset is far above the noise
    path = tmp_path / "kinematics.yaml"
    path.write_text(ur_kinematics_yaml(kinematics, "calib_test", []))
    regenerated = expand_xacro(UR_XACRO, {"ur_type": "ur10e", "kinematics_params": str(path)})
    calibrated_urdf = export_urdf(model, result.fit.calibrated, result.fit.layout)
    assert_same_fk(calibrated_urdf, regenerated, n=20, skip=("tool0",))
    for q in np.random.default_rng(1).uniform(-np.pi, np.pi, (20, 6)):
        assert_se3_close(
            frames_at(regenerated, q)["tool0"] @ offset.correction,
            frames_at(calibrated_urdf, q)["tool0"],
            1e-9,
            1e-9,
        )


def test_xacro_overlay_regenerated_by_xacro_is_the_calibrated_urdf(tmp_path):
    """Our own xacro arm takes every origin from a YAML: with the overlay given instead, xacro makes
    the calibrated URDF (FK at every link, 50 configurations); the overlay reads back."""
    model = load_xacro(ARM_XACRO, ["tcp"])
    _, result = calibrate(model, tool_block=True, seed=11)
    calibration = calibration_of(result)
    calibrated_urdf = export_urdf(model, result.fit.calibrated, result.fit.layout)
    overlay = tmp_path / "origins.yaml"
    overlay.write_text(xacro_overlay_yaml(model, calibration))
    regenerated = expand_xacro(ARM_XACRO, {"origins": str(overlay)})
    links = assert_same_fk(calibrated_urdf, regenerated)
    assert links == {"base", "column", "turret", "upper_arm", "forearm", "hand", "tcp"}
    assert_same_fk(
        expand_xacro(ARM_XACRO), model.source_urdf, n=2
    )  # the nominal: our own file's values
    back = read_xacro_overlay(overlay)
    assert (
        set(back.origins)
        == set(calibration.origins)
        == {"pan", "lift", "elbow", "wrist", "tool_mount"}
    )
    for name, T in calibration.origins.items():
        assert_se3_close(back.origins[name], T, 1e-15, 1e-15, msg=name)
    with pytest.raises(
        AssertionError
    ):  # the check can fail: the nominal robot is not the calibrated one
        assert_same_fk(calibrated_urdf, expand_xacro(ARM_XACRO), n=1)
