"""Chains between two frames of one robot: a frame measured relative to another (a hand from the
sole a humanoid stands on). Forward kinematics against Pinocchio, the Jacobian against finite
differences, only the joints between them calibrated, a 15-joint humanoid chain fitted to the
noise floor, and bad bases refused."""

import numpy as np
import pinocchio as pin
import pytest
from test_jacobians import numeric_jacobian, registration_of, setup
from test_model import TWO_BRANCHES

from modcal_pin import IdentifyOptions, Problem, error_layout, evaluate, identify, load_model
from modcal_pin.cli import main
from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.engine.residuals import Linearizer
from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.loading import from_urdf_text

HUMANOID = ("talos", "gripper_left_base_link", "left_sole_link")


def test_the_chain_is_the_path_between_the_frames_and_fk_is_relative():
    tree = from_urdf_text(TWO_BRANCHES, ["tip_c"])
    seen = tree.seen_from("tip_b")
    assert tree.joints == ("ja", "jc") and seen.joints == ("jb", "jc")  # ja moves both alike
    values = np.random.default_rng(0).uniform(-1, 1, (6, 2)) * [0.1, 1.0]
    pm = tree.pinocchio_model()
    data = pm.createData()
    expected = []
    for q in seen.configurations(values):
        pin.framesForwardKinematics(pm, data, q)
        b, c = (data.oMf[pm.getFrameId(n)] for n in ("tip_b", "tip_c"))
        expected.append(b.actInv(c).homogeneous)
    np.testing.assert_allclose(seen.frame_placements(values), expected, atol=1e-14)
    by_products = seen.kinematics(values, [seen.frame_ids[0]] * 6)[0].homogeneous()
    np.testing.assert_allclose(by_products, expected, atol=1e-14)
    assert seen.with_pinocchio_model(pm).base == "tip_b" and seen.seen_from(None).base is None


@pytest.mark.parametrize(
    "measure,frame", [("pose", "local"), ("pose", "world"), ("position", "local")]
)
@pytest.mark.parametrize(
    "frames,base",
    # ja moves tip_c and tip_b alike, but the root link's rows relative to tip_b
    [(["tip_c"], "tip_b"), (["tip_c", "base"], "tip_b"), (["tip_b"], "base")],
)
def test_the_jacobian_of_a_chain_between_frames_matches_finite_differences(
    measure, frame, frames, base
):
    model = from_urdf_text(TWO_BRANCHES, frames).seen_from(base)
    geometry, data, T, off = setup(
        model,
        seed=4,
        offsets=True,
        tool="auto",
        registration=True,
        translation_only=measure == "position",
    )
    lin = Linearizer(geometry, data, measure, frame, "adjoint")
    analytic = lin.evaluate(geometry.build(T, off), off, registration_of(geometry, T)).jacobian
    numeric = numeric_jacobian(geometry, data, T, off, measure, frame, False)
    assert np.max(np.abs(analytic - numeric)) < 1e-8


def test_a_humanoid_chain_from_sole_to_gripper_is_fitted_to_the_noise_floor():
    name, tool, sole = HUMANOID
    model = load_model(name, [tool]).seen_from(sole)
    assert len(model.joints) == 15 and model.joints[0].startswith("leg_left")
    assert not any(j.startswith(("leg_right", "arm_right", "head")) for j in model.joints)
    rng = np.random.default_rng(1)
    layout = error_layout(model)
    truth = apply_errors(model, random_errors(layout, rng, 1e-3, 1e-3, 0.0))

    def measured(n):
        values = random_configurations(model, n, rng)
        return simulate_measurements(truth, values, rng, "pose", 5e-5, 1e-4)

    train, held_out = measured(120), measured(60)
    options = IdentifyOptions(noise_m=5e-5, noise_rad=1e-4)
    result = identify(Problem(model, train, layout, known_base=True, known_marker=True), options)
    floor = evaluate(truth, held_out).rms_position_m
    assert evaluate(model, held_out).rms_position_m > 20 * floor
    assert evaluate(result.fit.calibrated, held_out).rms_position_m < 1.15 * floor


def test_bad_bases_are_named():
    with pytest.raises(UnknownNameError, match="unknown frame 'nowhere'"):
        from_urdf_text(TWO_BRANCHES, ["tip_c"]).seen_from("nowhere")
    with pytest.raises(ModcalError, match="does not move relative to the base frame 'c'"):
        from_urdf_text(TWO_BRANCHES, ["tip_c"]).seen_from("c")
    geometry, data, *_ = setup(from_urdf_text(TWO_BRANCHES, ["tip_c"]).seen_from("tip_b"), seed=1)
    with pytest.raises(InvalidValueError, match="jacobian='adjoint'"):
        Linearizer(geometry, data, "pose", "local", "regressor")


def test_the_command_line_calibrates_a_chain_between_frames(tmp_path, capsys):
    name, tool, sole = HUMANOID
    train, out = tmp_path / "t.csv", tmp_path / "cal.urdf"
    frames = ["--tool", tool, "--base", sole]
    assert main(["simulate", name, *frames, "--poses", "80", "-o", str(train), "--seed", "2"]) == 0
    assert f"its frame '{sole}'" in capsys.readouterr().out
    assert main(["calibrate", name, str(train), *frames, "-o", str(out)]) == 0
    assert f"base frame '{sole}'" in capsys.readouterr().out
    assert main(["calibrate", name, str(train), "--tool", tool, "--base", "nowhere"]) == 1
    assert "unknown frame 'nowhere'" in capsys.readouterr().err
