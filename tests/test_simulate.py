import numpy as np
import pytest
from conftest import arm
from test_model import TWO_BRANCHES

from modcal_pin.engine.error_model import error_layout
from modcal_pin.exceptions import InvalidValueError
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import rotation_angle


def test_seeded_and_within_limits():
    model = arm("tiago_no_hand")
    a = random_configurations(model, 500, np.random.default_rng(4))
    b = random_configurations(model, 500, np.random.default_rng(4))
    assert np.array_equal(a, b)
    lo, hi = model.joint_limits()
    assert np.all(a >= lo) and np.all(a <= hi)
    kinova = arm("kinova")
    c = random_configurations(kinova, 500, np.random.default_rng(0))
    lo, hi = kinova.joint_limits()
    continuous = np.array([k == "continuous" for k in kinova.joint_kinds])
    assert np.all(np.abs(c[:, continuous]) <= np.pi) and np.all((c >= lo) & (c <= hi))


def test_error_scales():
    layout = error_layout(arm("tiago_no_hand"), offsets=True)
    x = random_errors(
        layout, np.random.default_rng(1), error_m=2e-3, error_rad=3e-3, offset_rad=4e-3
    ).values
    lengths = layout.is_length & ~np.array([n.endswith(".dq") for n in layout.names])
    offsets = np.array([n.endswith(".dq") for n in layout.names])
    assert 1e-3 < np.std(x[lengths]) < 3e-3
    assert 2e-3 < np.std(x[~layout.is_length & ~offsets]) < 4e-3
    assert x[layout.index("torso_lift_joint.dq")] != 0.0  # prismatic offset in metres
    with pytest.raises(InvalidValueError, match="error_m = -1"):
        random_errors(layout, np.random.default_rng(1), error_m=-1)


def test_noise_statistics_and_rows():
    model = arm("ur10")
    rng = np.random.default_rng(2)
    values = random_configurations(model, 4000, rng)
    noisy = simulate_measurements(model, values, rng, "pose", noise_m=1e-4, noise_rad=2e-3)
    exact = model.frame_placements(values)
    assert np.std(noisy.positions - exact[:, :3, 3]) == pytest.approx(1e-4, rel=0.05)
    angles = rotation_angle(np.swapaxes(exact[:, :3, :3], 1, 2) @ noisy.rotations)
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(2e-3 * np.sqrt(3), rel=0.05)
    points = simulate_measurements(model, values[:3], rng, "position")
    assert points.rotations is None and np.allclose(points.positions, exact[:3, :3, 3])


def test_several_frames_give_a_frame_column():
    model = from_urdf_text(TWO_BRANCHES, ["tip_b", "tip_c"])
    rng = np.random.default_rng(0)
    data = simulate_measurements(model, random_configurations(model, 5, rng), rng)
    assert len(data) == 10 and data.frames[:2] == ("tip_b", "tip_c")
    with pytest.raises(InvalidValueError, match="measure 'points'"):
        simulate_measurements(model, data.joint_values[:1], rng, "points")
    with pytest.raises(InvalidValueError, match="integer >= 1"):
        random_configurations(model, 0, rng)
