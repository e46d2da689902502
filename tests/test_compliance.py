"""Joint compliance: gravity torques against Pinocchio built independently, the compliance columns
against finite differences, compliances recovered with the geometry at the noise floor, what the
data cannot see named, files round-tripped, and bad input refused."""

import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import arm, perturbed

from modcal_pin import (
    Calibration,
    JointCompliances,
    Payload,
    compliance_blocks,
    deflector,
    error_layout,
    evaluate,
    identify,
    load_calibration,
)
from modcal_pin.cli import main
from modcal_pin.engine.compliance import Deflection
from modcal_pin.engine.error_geometry import ErrorGeometry, ErrorParameters
from modcal_pin.engine.error_model import registration_blocks
from modcal_pin.engine.identify import Problem
from modcal_pin.engine.options import IdentifyOptions
from modcal_pin.engine.registration import Registration
from modcal_pin.engine.residuals import Linearizer
from modcal_pin.exceptions import InvalidValueError, ModcalError
from modcal_pin.measurements.measurement_files import csv_text, read_csv
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.planning.simulate import simulate_measurements
from modcal_pin.robot.gravity import GravityLoad
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import error_transform, log6, relative

BENDING = ("shoulder_lift_joint", "elbow_joint", "wrist_1_joint")
TRUE_C = {"shoulder_lift_joint": 6e-6, "elbow_joint": 4e-6, "wrist_1_joint": 8e-6}


def pinocchio_torques(model, values, mass=0.0, com=(0.0, 0.0, 0.0)):
    """Gravity torques of the chain joints by Pinocchio alone: the payload appended as a body."""
    pm = model.pinocchio_model()
    frame = pm.frames[model.frame_ids[0]]
    if mass:
        placement = frame.placement * pin.SE3(np.eye(3), np.asarray(com, float))
        pm.appendBodyToJoint(
            frame.parentJoint, pin.Inertia(mass, np.zeros(3), np.zeros((3, 3))), placement
        )
    data = pm.createData()
    Q = model.configurations(values)
    v = [pm.joints[j].idx_v for j in model.joint_ids]
    return np.array([pin.computeGeneralizedGravity(pm, data, q)[v] for q in Q])


def test_gravity_torques_match_pinocchio_with_a_payload_appended():
    model = arm("ur10")
    values = np.random.default_rng(0).uniform(-3, 3, (7, model.n_joints))
    com = (0.01, -0.02, 0.15)
    load = GravityLoad(model, model.joints, Payload(4.0, com))
    np.testing.assert_allclose(
        load.torques(values), pinocchio_torques(model, values, 4.0, com), atol=1e-9
    )
    masses = np.array([0.0, 1.0, 2.0, 4.0, 0.5, 3.0, 9.0])
    expected = [
        pinocchio_torques(model, values[n : n + 1], m, com)[0] for n, m in enumerate(masses)
    ]
    np.testing.assert_allclose(load.torques(values, masses), expected, atol=1e-9)
    assert np.abs(load.torques(values)[:, 0]).max() < 1e-9  # UR10's first axis is vertical


def deflected_prediction(geometry, values, T, off, registration, point_index):
    """T_device_base FK(q - c tau) T_frame_marker by plain model building and Pinocchio torques."""
    model, layout = geometry.model, geometry.layout
    bent = np.array(values, dtype=float)
    tau = pinocchio_torques(model, values)
    for k, b in enumerate(layout.blocks):
        if b.kind == "compliance":
            j = model.joints.index(b.name)
            bent[:, j] -= off[k] * tau[:, j]
    poses = geometry.build(T, off).frame_placements(bent)
    return registration.predict(poses, point_index)


@pytest.mark.parametrize("measure,frame", [("pose", "local"), ("pose", "world"), ("position", "")])
@pytest.mark.parametrize("jacobian", ["adjoint", "regressor"])
def test_compliance_columns_match_finite_differences(measure, frame, jacobian):
    model = arm("ur10")
    robot = compliance_blocks(error_layout(model, offsets=True, tool=True), BENDING)
    layout = registration_blocks(robot, model.frames, translation_only=measure == "position")
    rng = np.random.default_rng(3)
    geometry = ErrorGeometry(model, layout)
    x = rng.normal(0, 1e-2, layout.size)
    x[layout.is_compliance] = [5e-6, 3e-6, 7e-6]
    params = ErrorParameters(layout, x)
    T, off = geometry.transforms(params), geometry.offsets(params)
    values = rng.uniform(-3, 3, (5, model.n_joints))
    base, marker = T[layout.blocks.index(next(b for b in layout.blocks if b.kind == "base"))], T[-1]
    registration = Registration(base, model.frames, marker[None])
    probe = MeasurementSet(model.joints, values, np.zeros((5, 3)))
    index = np.zeros(5, int)
    P0 = deflected_prediction(geometry, values, T, off, registration, index)
    data = MeasurementSet(model.joints, values, P0[:, :3, 3], P0[:, :3, :3])
    deflection = Deflection(model, layout, values)
    lin = Linearizer(
        geometry,
        data if measure == "pose" else probe,
        measure,
        frame or "local",
        jacobian,
        deflection,
    )
    J = lin.evaluate(geometry.build(T, off), off, registration).jacobian

    def predict(i, step):
        T2, off2 = T.copy(), off.copy()
        k = next(k for k, sl in enumerate(layout.slices) if sl.start <= i < sl.stop)
        c = i - layout.slices[k].start
        if layout.blocks[k].components[c] in ("dq", "c"):
            off2[k] += step
        else:
            e = np.zeros(6)
            e[c] = step
            T2[k] = T2[k] @ error_transform(e, False)
        base2 = T2[layout.blocks.index(next(b for b in layout.blocks if b.kind == "base"))]
        return deflected_prediction(
            geometry, values, T2, off2, Registration(base2, model.frames, T2[-1][None]), index
        )

    for i in range(layout.size):
        eps = 1e-9 if layout.is_compliance[i] else 1e-6
        plus, minus = predict(i, eps), predict(i, -eps)
        for n in range(5):
            if measure == "position":
                numeric = (plus[n, :3, 3] - minus[n, :3, 3]) / (2 * eps)
            elif frame == "local":
                numeric = (log6(relative(P0[n], plus[n])) - log6(relative(P0[n], minus[n]))) / (
                    2 * eps
                )
            else:
                inverse = np.linalg.inv(P0[n])
                numeric = (log6(plus[n] @ inverse) - log6(minus[n] @ inverse)) / (2 * eps)
            scale = max(1.0, np.abs(numeric).max())
            np.testing.assert_allclose(J[n, :, i], numeric, atol=2e-5 * scale, err_msg=str(i))


def bent_data(model, truth, values, rng, compliances=TRUE_C, masses=None):
    """Pose data of ``truth`` at ``values`` bent by ``compliances`` (0.05 mm / 0.1 mrad noise),
    with the commanded values as readings."""
    bending = JointCompliances(compliances, model.frames[0])
    bent = bending.deflected(model, values, None, masses)
    data = simulate_measurements(truth, bent, rng, "pose", 5e-5, 1e-4)
    data = data.with_joint_values(model.joints, values)
    return data if masses is None else MeasurementSet(*_fields(data), payload_kg=masses)


def _fields(data):
    return data.joint_names, data.joint_values, data.positions, data.rotations


@pytest.fixture(scope="module")
def ur10_fits():
    model = arm("ur10")
    truth, _ = perturbed(model, seed=5)
    rng = np.random.default_rng(11)
    train, held_out = (bent_data(model, truth, _configurations(model, rng, 80), rng) for _ in "ab")
    options = IdentifyOptions(noise_m=5e-5, noise_rad=1e-4)
    geometric = error_layout(model, offsets=True, tool=True)
    fits = {
        name: identify(Problem(model, train, layout, known_base=True, known_marker=True), options)
        for name, layout in (
            ("geometric", geometric),
            ("compliant", compliance_blocks(geometric, BENDING)),
        )
    }
    floor = evaluate(truth, JointCompliances(TRUE_C, "tool0").deflected_data(model, held_out))
    return model, fits, held_out, floor


def _configurations(model, rng, n):
    return rng.uniform(-np.pi, np.pi, (n, model.n_joints))


def test_compliances_are_recovered_with_the_geometry_at_the_noise_floor(ur10_fits):
    model, fits, held_out, floor = ur10_fits
    compliant, geometric = fits["compliant"], fits["geometric"]
    found = compliant.fit.compliances
    for joint, truth in TRUE_C.items():
        k = compliant.fit.layout.index(f"{joint}.c")
        assert abs(found.values[joint] - truth) < 3 * compliant.fit.std[k], joint
    after = evaluate(compliant.fit.calibrated, compliant.fit.bent(held_out)).rms_position_m
    geometric_only = evaluate(geometric.fit.calibrated, held_out).rms_position_m
    assert after < 1.1 * floor.rms_position_m
    assert geometric_only > 1.5 * floor.rms_position_m
    assert geometric.fit.compliances is None


def test_a_vertical_first_axis_is_named_unidentifiable_and_given_no_number():
    model = arm("ur10")
    truth, _ = perturbed(model, seed=2)
    rng = np.random.default_rng(2)
    data = bent_data(model, truth, _configurations(model, rng, 40), rng)
    layout = compliance_blocks(error_layout(model), ("shoulder_pan_joint", "elbow_joint"))
    result = identify(Problem(model, data, layout, known_base=True, known_marker=True))
    assert not result.fit.identifiable[layout.index("shoulder_pan_joint.c")]
    assert set(result.fit.compliances.values) == {"elbow_joint"}
    from modcal_pin.output.report import report_dict

    report = report_dict(result)
    assert report["compliance"]["unidentifiable"] == ["shoulder_pan_joint"]
    assert "shoulder_pan_joint" not in report["compliance"]["joints"]
    unit = {p["name"]: p["unit"] for p in report["parameters"]}
    assert unit["elbow_joint.c"] == "rad/(N m)"


def test_the_report_and_overlay_carry_the_compliances_and_the_deflector_bends_q(tmp_path, capsys):
    train, report, overlay = tmp_path / "t.csv", tmp_path / "r.json", tmp_path / "o.yaml"
    truth_c = tmp_path / "c.json"
    common = ["--tool", "tool0", "--seed", "4"]
    assert main(["simulate", "ur10", "--poses", "60", "-o", str(train), *common,
                 "--compliance", ",".join(BENDING), "--compliance-std", "5e-6",
                 "--compliance-out", str(truth_c), "--payload-kg", "3"]) == 0  # fmt: skip
    assert "payload_kg" in train.read_text().splitlines()[0]
    assert main(["calibrate", "ur10", str(train), "--tool", "tool0", "--known-base",
                 "--known-marker", "--compliance", ",".join(BENDING), "--payload-kg", "3",
                 "--report", str(report), "--overlay", str(overlay)]) == 0  # fmt: skip
    capsys.readouterr()
    from_report, from_overlay = load_calibration(report), load_calibration(overlay)
    assert from_report.compliance == from_overlay.compliance
    assert set(from_report.compliance.values) == set(BENDING)
    found = json.loads(report.read_text())["compliance"]
    assert set(found["std"]) == set(BENDING)
    assert found["payload"] == {"mass_kg": 3.0, "com_m": [0.0, 0.0, 0.0]}
    import yaml

    in_overlay = yaml.safe_load(overlay.read_text())["compliance"]
    assert in_overlay["std"] == pytest.approx(found["std"], rel=1e-12)
    model = arm("ur10")
    q = np.random.default_rng(1).uniform(-2, 2, (3, model.nq))
    payload = Payload(2.0, (0.0, 0.0, 0.1))
    bent = deflector(model.pinocchio_model(), report).deflected(q, payload)
    tau = pinocchio_torques(model, model.chain_values(q), 2.0, (0.0, 0.0, 0.1))
    c = np.array([from_report.compliance.values.get(j, 0.0) for j in model.joints])
    np.testing.assert_allclose(model.chain_values(bent), model.chain_values(q) - c * tau)
    one = deflector(model.pinocchio_model(), from_report).deflected(q[0])
    assert one.shape == (model.nq,)
    with pytest.raises(ModcalError, match="no joint compliances"):
        deflector(model.pinocchio_model(), Calibration({}))


def test_payload_masses_round_trip_through_the_csv(tmp_path):
    model = arm("ur10")
    values = np.zeros((3, model.n_joints))
    data = MeasurementSet(model.joints, values, np.ones((3, 3)), payload_kg=[0.0, 5.0, 10.0])
    path = tmp_path / "d.csv"
    path.write_text(csv_text(data))
    np.testing.assert_array_equal(read_csv(path).payload_kg, [0.0, 5.0, 10.0])
    np.testing.assert_array_equal(read_csv(path).subset([2, 0]).payload_kg, [10.0, 0.0])
    text = path.read_text().replace(",5.0\n", ",heavy\n")
    path.write_text(text)
    with pytest.raises(InvalidValueError, match="row 2, column 'payload_kg': 'heavy'"):
        read_csv(path)
    path.write_text(text.replace(",heavy\n", ",-1.0\n"))
    with pytest.raises(InvalidValueError, match="payload mass must be 0 or more"):
        read_csv(path)


NO_INERTIA = """<robot name="bare">
  <link name="base"/><link name="upper"/><link name="tip"/>
  <joint name="lift" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tool" type="fixed"><parent link="upper"/><child link="tip"/>
    <origin xyz="0.5 0 0"/></joint>
</robot>"""


def test_a_urdf_without_inertias_is_refused_naming_its_links():
    model = from_urdf_text(NO_INERTIA, ["tip"])
    data = MeasurementSet(model.joints, np.zeros((4, 1)), np.zeros((4, 3)))
    layout = compliance_blocks(error_layout(model), ["lift"])
    with pytest.raises(ModcalError, match=r"lift.*no mass.*\['upper', 'tip'\]"):
        identify(Problem(model, data, layout, known_base=True, known_marker=True))
    with pytest.raises(InvalidValueError, match="payload mass -1"):
        Payload(-1.0)


@pytest.mark.parametrize(
    "flags,message",
    [
        (["--compliance", "ee_fixed_joint"], "a fixed joint cannot bend"),
        (["--compliance", "nonsense"], "compliance needs movable"),
        (["--compliance", "all", "--payload-kg", "-2"], "payload mass must be 0 kg or more"),
        (["--compliance", "all", "--payload-com", "1,2"], "give three numbers"),
        (["--payload-kg", "2"], "give --compliance too"),
    ],
)
def test_bad_compliance_flags_are_one_line_errors_and_write_nothing(
    tmp_path, capsys, flags, message
):
    train = tmp_path / "t.csv"
    assert main(["simulate", "ur10", "--tool", "tool0", "--poses", "30", "-o", str(train)]) == 0
    capsys.readouterr()
    out = tmp_path / "cal.urdf"
    code = main(["calibrate", "ur10", str(train), "--tool", "tool0", "-o", str(out), *flags])
    err = capsys.readouterr().err.strip()
    assert code == 1 and message in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def heavier(model, factor, joints=None):
    """``model`` with the inertias (mass, first and second moments) of ``joints`` (indices; None:
    all) scaled by ``factor``."""
    pm = model.pinocchio_model()
    for j in range(1, pm.njoints) if joints is None else joints:
        pm.inertias[j] = pin.Inertia.FromDynamicParameters(
            pm.inertias[j].toDynamicParameters() * factor
        )
    return model.with_pinocchio_model(pm)


@pytest.mark.parametrize("which", ["all links", "the forearm"])
def test_what_a_10_percent_inertia_error_does(ur10_fits, which):
    """The fit takes gravity torques from the nominal inertias. Every inertia 10 % heavier in the
    truth scales every torque by 1.1: the compliances absorb it exactly (each comes out 1.1x the
    truth) and predictions keep the floor. One link 10 % heavier changes the torques' shape; the
    compliances then absorb most of it, and the held-out error stays near the floor."""
    model, _, _, _ = ur10_fits
    forearm = [model.joint_ids[model.joints.index("elbow_joint")]]
    true_model = heavier(model, 1.1, None if which == "all links" else forearm)
    truth, _ = perturbed(model, seed=5)
    rng = np.random.default_rng(12)
    bending = JointCompliances(TRUE_C, "tool0")

    def data(n):
        values = _configurations(model, rng, n)
        bent = bending.deflected(true_model, values)
        return simulate_measurements(truth, bent, rng, "pose", 5e-5, 1e-4).with_joint_values(
            model.joints, values
        )

    train, held_out = data(80), data(80)
    layout = compliance_blocks(error_layout(model, offsets=True, tool=True), BENDING)
    options = IdentifyOptions(noise_m=5e-5, noise_rad=1e-4)
    result = identify(Problem(model, train, layout, known_base=True, known_marker=True), options)
    floor = evaluate(truth, bending.deflected_data(true_model, held_out)).rms_position_m
    after = evaluate(result.fit.calibrated, result.fit.bent(held_out)).rms_position_m
    if which == "all links":
        for joint, c in TRUE_C.items():
            std = result.fit.std[layout.index(f"{joint}.c")]
            assert abs(result.fit.compliances.values[joint] - 1.1 * c) < 3 * std, joint
        assert after < 1.1 * floor
    else:
        assert after < 1.2 * floor


def test_the_calibration_predicts_its_own_rows_and_constant_torques_get_no_value():
    """Every compliance the fit used is in the calibration (also those the data determine only
    with other parameters), so its bent rows reproduce the fit's own figures; TIAGo's torso lift
    (a vertical prismatic joint: its torque, the weight it lifts, never changes) and first arm
    joint (a vertical axis) get no value."""
    model = arm("tiago_no_hand")
    truth, _ = perturbed(model, seed=3)
    rng = np.random.default_rng(3)
    values = rng.uniform(*model.joint_limits(), (60, model.n_joints))
    bending = {"arm_2_joint": 5e-5, "arm_4_joint": 8e-5}
    data = bent_data(model, truth, values, rng, bending)
    layout = compliance_blocks(error_layout(model), model.joints)
    result = identify(Problem(model, data, layout, known_base=True, known_marker=True))
    found = result.fit.compliances.values
    assert "torso_lift_joint" not in found and "arm_1_joint" not in found
    assert {"arm_2_joint", "arm_4_joint"} <= set(found)
    again = evaluate(result.fit.calibrated, result.fit.bent(data), "pose")
    assert abs(again.rms_position_m - result.statistics.after.rms_position_m) < 1e-12
