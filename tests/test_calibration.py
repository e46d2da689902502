"""Calibrations for Pinocchio users: a Calibration from a result, a report or an overlay, applied to
the user's own pin.Model (q of size nq), and the chain-value <-> q conversions of KinematicModel."""

import json

import numpy as np
import pinocchio as pin
import pytest
import yaml
from conftest import arm, perturbed

import modcal_pin
from modcal_pin import (
    Calibration,
    InvalidValueError,
    ModcalError,
    UnknownNameError,
    apply_calibration,
    load_calibration,
)
from modcal_pin.cli import main
from modcal_pin.output.calibration import calibration_between, origin_entry
from modcal_pin.output.export import export_urdf
from modcal_pin.robot.loading import example_robot_data_urdf, from_urdf_file
from modcal_pin.robot.spatial import matrix_to_quaternion

TOLERANCE = 1e-12


def max_frame_difference(
    model_a: pin.Model, model_b: pin.Model, n: int = 25, seed: int = 0
) -> float:
    """Largest difference of any frame's world pose (data.oMf) at random configurations q (size
    nq)."""
    assert model_a.nq == model_b.nq and [f.name for f in model_a.frames] == [
        f.name for f in model_b.frames
    ]
    pin.seed(seed)
    data_a, data_b = model_a.createData(), model_b.createData()
    lower, upper = model_b.lowerPositionLimit.copy(), model_b.upperPositionLimit.copy()
    lower[~np.isfinite(lower)], upper[~np.isfinite(upper)] = -1.0, 1.0  # a free flyer's translation
    worst = 0.0
    for _ in range(n):
        q = pin.randomConfiguration(model_b, lower, upper)
        pin.framesForwardKinematics(model_a, data_a, q)
        pin.framesForwardKinematics(model_b, data_b, q)
        worst = max(
            worst,
            max(
                np.abs(a.homogeneous - b.homogeneous).max() for a, b in zip(data_a.oMf, data_b.oMf)
            ),
        )
    return worst


def nominal_pin_model(robot: str, root_joint=None) -> pin.Model:
    """The user's own model: pin.buildModelFromUrdf of the example-robot-data URDF."""
    path, _ = example_robot_data_urdf(robot)
    return (
        pin.buildModelFromUrdf(str(path))
        if root_joint is None
        else pin.buildModelFromUrdf(str(path), root_joint)
    )


def placements(model: pin.Model) -> list[np.ndarray]:
    joints = [M.homogeneous.copy() for M in model.jointPlacements]
    return joints + [f.placement.homogeneous.copy() for f in model.frames]


# -- the public API --------------------------------------------------------------------------------
def test_every_exported_name_is_defined():
    namespace = {}
    exec("from modcal_pin import *", namespace)
    for name in modcal_pin.__all__:
        assert getattr(modcal_pin, name, None) is not None, name
        assert namespace[name] is getattr(modcal_pin, name)
    assert len(set(modcal_pin.__all__)) == len(modcal_pin.__all__)
    for name in (
        "Calibration",
        "apply_calibration",
        "load_calibration",
        "calibration_of",
        "random_configurations",
        "random_errors",
        "simulate_measurements",
        "predicted_position_std",
        "Registration",
        "load_model",
        "identify",
        "export_urdf",
    ):
        assert name in modcal_pin.__all__


# -- apply_calibration: the user's pin.Model gets the calibrated URDF's kinematics -----------------
@pytest.mark.parametrize("robot", ["ur10", "panda", "tiago_no_hand"])
def test_applied_calibration_matches_the_calibrated_urdf(robot):
    model = arm(robot)
    truth, layout = perturbed(model, seed=4)  # 7-parameter errors ~1e-3 with the tool block
    assert any(b.kind == "fixed" for b in layout.blocks) and any(b.offset for b in layout.blocks)
    calibration = calibration_between(model, truth, layout)
    assert set(calibration.joints) == {b.name for b in layout.blocks}
    calibrated_urdf = pin.buildModelFromXML(export_urdf(model, truth, layout))

    nominal = nominal_pin_model(robot)
    untouched = placements(nominal)
    applied = apply_calibration(nominal, calibration)
    assert all(
        np.array_equal(a, b) for a, b in zip(untouched, placements(nominal))
    )  # the input is left alone
    assert max_frame_difference(nominal, calibrated_urdf) > 1e-4  # the errors show
    assert max_frame_difference(applied, calibrated_urdf) < TOLERANCE
    # links merged through a moved fixed joint take their inertia along, as the URDF parser would
    for a, b in zip(applied.inertias, calibrated_urdf.inertias):
        np.testing.assert_allclose(
            a.toDynamicParameters(), b.toDynamicParameters(), rtol=0, atol=1e-12
        )
    assert list(applied.names) == list(nominal.names) and applied.nq == nominal.nq
    np.testing.assert_array_equal(applied.upperPositionLimit, nominal.upperPositionLimit)


def test_applied_calibration_works_on_a_floating_base_model():
    model = arm("tiago_no_hand")
    truth, layout = perturbed(model, seed=5)
    calibrated_urdf = pin.buildModelFromXML(
        export_urdf(model, truth, layout), pin.JointModelFreeFlyer()
    )
    applied = apply_calibration(
        nominal_pin_model("tiago_no_hand", pin.JointModelFreeFlyer()),
        calibration_between(model, truth, layout),
    )
    assert max_frame_difference(applied, calibrated_urdf) < TOLERANCE


def test_an_unknown_joint_names_the_joint_and_some_known_ones():
    T = np.eye(4)
    T[0, 3] = 0.1
    with pytest.raises(UnknownNameError, match=r"'no_such_joint'.*shoulder_pan_joint"):
        apply_calibration(nominal_pin_model("ur10"), Calibration({"no_such_joint": T}))
    with pytest.raises(InvalidValueError, match="pinocchio.Model"):
        apply_calibration("ur10", Calibration({}))


def test_a_calibration_is_read_only_and_holds_rigid_origins():
    T = np.eye(4)
    T[:3, 3] = (0.1, 0.2, 0.3)
    calibration = Calibration({"shoulder_pan_joint": T}, "ur10", "calib_x")
    T[0, 3] = 5.0  # the caller's array is copied
    assert calibration.origins["shoulder_pan_joint"][0, 3] == 0.1
    with pytest.raises(ValueError):
        calibration.origins["shoulder_pan_joint"][0, 3] = 1.0
    with pytest.raises(TypeError):
        calibration.origins["elbow_joint"] = np.eye(4)
    with pytest.raises(AttributeError):
        calibration.robot = "other"
    with pytest.raises(InvalidValueError, match="not a rigid transform"):
        Calibration({"shoulder_pan_joint": np.diag([2.0, 1.0, 1.0, 1.0])})
    with pytest.raises(InvalidValueError, match="NaN"):
        Calibration({"shoulder_pan_joint": np.full((4, 4), np.nan)})
    entry = origin_entry(T)
    assert entry["xyz"] == [5.0, 0.2, 0.3] and entry["quaternion"] == [0.0, 0.0, 0.0, 1.0]


# -- from the command line's files -----------------------------------------------------------------
@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("calibration")
    files = {
        k: str(folder / v)
        for k, v in (
            ("csv", "data.csv"),
            ("truth", "truth.urdf"),
            ("urdf", "cal.urdf"),
            ("report", "report.json"),
            ("overlay", "overlay.yaml"),
        )
    }
    assert (
        main(
            [
                "simulate",
                "ur10",
                "--tool",
                "tool0",
                "--poses",
                "40",
                "-o",
                files["csv"],
                "--truth-out",
                files["truth"],
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "calibrate",
                "ur10",
                files["csv"],
                "--tool",
                "tool0",
                "--known-base",
                "--known-marker",
                "-o",
                files["urdf"],
                "--report",
                files["report"],
                "--overlay",
                files["overlay"],
            ]
        )
        == 0
    )
    return files


def test_the_report_holds_the_calibrated_origins(calibrated):
    report = json.loads(open(calibrated["report"]).read())
    section = report["calibrated_origins"]
    assert set(section) == {b["name"] for b in report["blocks"] if b["kind"] in ("joint", "fixed")}
    calibrated_model = from_urdf_file(calibrated["urdf"], ["tool0"])
    from modcal_pin.engine.error_geometry import ErrorGeometry

    for joint, entry in section.items():
        T = np.array(entry["matrix"])
        np.testing.assert_allclose(
            T, ErrorGeometry.local_origin(calibrated_model, joint), rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(entry["xyz"], T[:3, 3], rtol=0, atol=0)
        np.testing.assert_allclose(
            entry["quaternion"], matrix_to_quaternion(T[:3, :3]), rtol=0, atol=1e-15
        )


def test_report_and_overlay_give_the_same_calibration(calibrated):
    from_report = load_calibration(calibrated["report"])
    from_overlay = load_calibration(calibrated["overlay"])
    assert from_report.joints == from_overlay.joints and len(from_report.joints) == 7
    assert from_report.robot == from_overlay.robot == "ur10"
    assert from_report.hash == from_overlay.hash and from_report.hash.startswith("calib_")
    for joint in from_report.joints:
        np.testing.assert_allclose(
            from_report.origins[joint], from_overlay.origins[joint], rtol=0, atol=TOLERANCE
        )


@pytest.mark.parametrize("which", ["report", "overlay"])
def test_a_loaded_calibration_gives_the_calibrated_urdf_kinematics(calibrated, which):
    calibrated_urdf = pin.buildModelFromUrdf(calibrated["urdf"])
    nominal = nominal_pin_model("ur10")
    assert max_frame_difference(nominal, calibrated_urdf) > 1e-5
    assert (
        max_frame_difference(
            apply_calibration(nominal, load_calibration(calibrated[which])), calibrated_urdf
        )
        < TOLERANCE
    )
    assert (
        max_frame_difference(apply_calibration(nominal, calibrated[which]), calibrated_urdf)
        < TOLERANCE
    )


def test_an_overlay_with_quaternions_is_read(tmp_path, calibrated):
    reference = load_calibration(calibrated["report"])
    kinematics = {
        joint: {
            "x": float(T[0, 3]),
            "y": float(T[1, 3]),
            "z": float(T[2, 3]),
            "roll": 9.0,
            "pitch": 9.0,
            "yaw": 9.0,  # the quaternion wins
            "quaternion": matrix_to_quaternion(T[:3, :3]).tolist(),
        }
        for joint, T in reference.origins.items()
    }
    path = tmp_path / "q.yaml"
    path.write_text(
        yaml.safe_dump({"robot": "ur10", "hash": reference.hash, "kinematics": kinematics})
    )
    loaded = load_calibration(path)
    for joint in reference.joints:
        np.testing.assert_allclose(
            loaded.origins[joint], reference.origins[joint], rtol=0, atol=TOLERANCE
        )


# -- bad inputs ------------------------------------------------------------------------------------
def test_bad_calibration_files_are_modcal_errors_naming_the_problem(tmp_path, calibrated):
    with pytest.raises(ModcalError, match=r"missing\.json.*does not exist"):
        load_calibration(tmp_path / "missing.json")
    with pytest.raises(ModcalError, match=r"data\.csv.*neither"):
        load_calibration(calibrated["csv"])
    (tmp_path / "binary.yaml").write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ModcalError, match="not a text file"):
        load_calibration(tmp_path / "binary.yaml")
    (tmp_path / "broken.json").write_text('{"calibrated_origins": ')
    with pytest.raises(ModcalError, match=r"broken\.json.*not valid JSON"):
        load_calibration(tmp_path / "broken.json")
    (tmp_path / "broken.yaml").write_text("kinematics: [\n")
    with pytest.raises(ModcalError, match=r"broken\.yaml.*neither JSON nor YAML"):
        load_calibration(tmp_path / "broken.yaml")
    (tmp_path / "other.json").write_text('{"robot": "ur10"}')
    with pytest.raises(ModcalError, match=r"neither a modcal calibrate --report.*robot"):
        load_calibration(tmp_path / "other.json")


def test_bad_values_in_a_report_are_named(tmp_path, calibrated):
    report = json.loads(open(calibrated["report"]).read())
    joint = next(iter(report["calibrated_origins"]))

    def load_with(change):
        edited = json.loads(json.dumps(report))
        change(edited["calibrated_origins"][joint])
        path = tmp_path / "edited.json"
        path.write_text(json.dumps(edited))
        return load_calibration(path)

    with pytest.raises(
        InvalidValueError, match=rf"edited\.json: calibrated_origins\.{joint}\.quaternion.*norm 2"
    ):
        load_with(lambda e: e.update(quaternion=[0.0, 0.0, 0.0, 2.0]))
    with pytest.raises(
        InvalidValueError, match=rf"calibrated_origins\.{joint}\.matrix\[0\]\[3\].*not a finite"
    ):
        load_with(lambda e: e["matrix"][0].__setitem__(3, float("nan")))
    with pytest.raises(InvalidValueError, match="quaternion and matrix give different rotations"):
        load_with(lambda e: e.update(quaternion=[1.0, 0.0, 0.0, 0.0]))
    with pytest.raises(InvalidValueError, match=r"\.xyz\[1\] = 'a': not a number"):
        load_with(lambda e: (e.pop("matrix"), e.update(xyz=[0.0, "a", 0.0])))
    without_section = {k: v for k, v in report.items() if k != "calibrated_origins"}
    (tmp_path / "old.json").write_text(json.dumps(without_section))
    with pytest.raises(ModcalError, match="no 'calibrated_origins' section"):
        load_calibration(tmp_path / "old.json")


def test_bad_values_in_an_overlay_are_named(tmp_path):
    def overlay(entry):
        path = tmp_path / "overlay.yaml"
        path.write_text(
            yaml.safe_dump(
                {"robot": "ur10", "hash": "calib_0", "kinematics": {"elbow_joint": entry}}
            )
        )
        return path

    good = {"x": 0.0, "y": 0.0, "z": 0.6, "roll": 0.0, "pitch": 0.0, "yaw": 0.0}
    assert load_calibration(overlay(good)).origins["elbow_joint"][2, 3] == 0.6
    with pytest.raises(
        InvalidValueError, match=r"overlay\.yaml: kinematics\.elbow_joint\.quaternion.*norm 2"
    ):
        load_calibration(overlay({**good, "quaternion": [0.0, 2.0, 0.0, 0.0]}))
    with pytest.raises(InvalidValueError, match=r"kinematics\.elbow_joint has no 'yaw'"):
        load_calibration(overlay({k: v for k, v in good.items() if k != "yaw"}))
    with pytest.raises(InvalidValueError, match=r"kinematics\.elbow_joint\.z = inf.*not a finite"):
        load_calibration(overlay({**good, "z": float("inf")}))
    with pytest.raises(InvalidValueError, match=r"kinematics\.elbow_joint\.x = True.*not a number"):
        load_calibration(overlay({**good, "x": True}))


# -- KinematicModel: Pinocchio configurations and back ---------------------------------------------
@pytest.mark.parametrize("robot", ["ur10", "panda", "tiago_no_hand", "kinova"])
def test_chain_values_invert_configurations(robot):
    model = arm(robot)
    rng = np.random.default_rng(2)
    values = rng.uniform(-np.pi + 1e-9, np.pi, (30, model.n_joints))
    lo, hi = model.joint_limits()
    values = np.clip(values, lo, hi)
    Q = model.configurations(values)
    assert Q.shape == (30, model.nq)
    np.testing.assert_allclose(model.chain_values(Q), values, rtol=0, atol=1e-14)
    np.testing.assert_allclose(model.chain_values(Q[3]), values[3:4], rtol=0, atol=1e-14)
    np.testing.assert_allclose(
        model.frame_placements_q(Q), model.frame_placements(values), rtol=0, atol=1e-14
    )


def test_kinova_has_continuous_joints_in_cos_sin_pairs():
    model = arm("kinova")
    assert "continuous" in model.joint_kinds and model.nq > model.n_joints
    values = np.linspace(-3.1, 3.1, model.n_joints)[None, :]
    np.testing.assert_allclose(
        model.chain_values(model.configurations(values)), values, rtol=0, atol=1e-14
    )


@pytest.mark.parametrize("robot", ["panda", "tiago_no_hand"])
def test_frame_placements_from_any_pinocchio_configuration(robot):
    model = arm(robot)
    reference = nominal_pin_model(robot)
    data = reference.createData()
    pin.seed(1)
    Q = np.array(
        [pin.randomConfiguration(reference) for _ in range(10)]
    )  # joints off the chain move too
    frame = reference.getFrameId(model.frames[0])
    expected = []
    for q in Q:
        pin.framesForwardKinematics(reference, data, q)
        expected.append(data.oMf[frame].homogeneous.copy())
    np.testing.assert_allclose(
        model.frame_placements_q(Q, model.frames[0]), expected, rtol=0, atol=1e-14
    )
    np.testing.assert_allclose(
        model.frame_placements(model.chain_values(Q)), expected, rtol=0, atol=1e-14
    )


def test_bad_pinocchio_configurations_are_named():
    model = arm("kinova")
    Q = model.configurations(np.zeros((2, model.n_joints)))
    with pytest.raises(
        InvalidValueError, match=rf"shape \(2, {model.n_joints}\); expected \(N, {model.nq}\)"
    ):
        model.chain_values(np.zeros((2, model.n_joints)))
    bad = Q.copy()
    bad[1, 4] = np.nan
    with pytest.raises(InvalidValueError, match=r"row 1 .*q\[4\].*finite"):
        model.chain_values(bad)
    bad = Q.copy()
    bad[0, :2] = (0.5, 0.5)  # the first joint is continuous: (cos, sin) of norm 0.707
    with pytest.raises(
        InvalidValueError, match=r"row 0 .*continuous joint 'j2s6s200_joint_1'.*unit vector"
    ):
        model.frame_placements_q(bad)
    with pytest.raises(InvalidValueError, match="must be numbers"):
        model.chain_values("abc")


def test_frame_placements_q_of_a_first_order_model_follow_its_matrix_products():
    model = arm("ur10")
    layout = modcal_pin.error_layout(model, offsets=True)
    errors = modcal_pin.random_errors(layout, np.random.default_rng(3), 1e-3, 1e-3, 1e-3)
    first_order = modcal_pin.apply_errors(model, errors, mode="first_order")
    assert not first_order.rigid
    values = modcal_pin.random_configurations(model, 5, np.random.default_rng(4))
    np.testing.assert_allclose(
        first_order.frame_placements_q(first_order.configurations(values)),
        first_order.frame_placements(values),
        rtol=0,
        atol=1e-14,
    )
