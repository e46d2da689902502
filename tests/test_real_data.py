"""Real recordings (examples/data), calibrated on the defaults (noise estimated, default tolerances):
held-out accuracy at least FIGAROH 1.0.2's on the same protocols, on the published split and as
the mean over ten splits, a URDF that stays the robot, and the same result when the calibrated
URDF is calibrated again without a prior."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent.parent / "examples"))
import real_data  # noqa: E402

from modcal_pin import (
    CsvOptions,
    IdentifyOptions,
    Problem,
    error_layout,
    evaluate,
    export_urdf,
    identify,
    load_model,
    read_csv,  # noqa: E402
)
from modcal_pin.robot.loading import from_urdf_text  # noqa: E402

FIGAROH_HELD_OUT_MM = {"tiago": 3.22, "talos": 0.77, "tiago_pro": 7.67}


@pytest.fixture(scope="module")
def lines():
    return {name: protocol() for name, protocol in real_data.PROTOCOLS.items()}


@pytest.mark.parametrize("name", ["tiago", "talos", "tiago_pro"])
def test_held_out_at_least_as_good_as_figaroh(lines, name):
    line = lines[name]
    after = line["held_out"]["after"]
    assert after["rms_position_mm"] <= FIGAROH_HELD_OUT_MM[name]
    assert line["held_out"]["before"]["rms_position_mm"] > 1.4 * after["rms_position_mm"]
    if name == "tiago_pro":
        assert after["rms_orientation_mrad"] <= 36.3


# FIGAROH 1.0.2 on the same ten splits (seeds 0-9): TALOS 0.778 mm geometric (0.752 with its
# compliance terms), TIAGo Pro 8.71 mm; modcal_pin with hand-picked noise levels gave 8.19 mm
FIGAROH_TEN_SPLITS_MM = {"talos": 0.752, "tiago_pro": 8.19}


@pytest.mark.parametrize("name", ["talos", "tiago_pro"])
@pytest.mark.slow
def test_ten_splits_beat_figaroh_with_no_origin_written_as_geometry_it_cannot_be(name):
    spread = real_data.over_splits(name, 10)
    assert spread["held_out_rms_position_mm"]["mean"] <= FIGAROH_TEN_SPLITS_MM[name]
    assert (
        spread["largest_origin_change_mm"]["max"] <= 10.0
    )  # TALOS moved 24-90 mm without the prior


def test_tiago_stays_the_robot(lines):
    line = lines["tiago"]
    assert line["largest_origin_change"]["mm"] < 20 and line["largest_origin_change"]["mrad"] < 100
    # 'before' is the nominal robot after registration (FIGAROH's 4.87 mm held-out), not the raw device frame
    assert 3.0 < line["held_out"]["before"]["rms_position_mm"] < 6.0


def test_tiago_with_four_markers(lines):
    per_marker = lines["tiago_4_markers"]["held_out_per_marker"]
    assert len(per_marker) == 4
    assert per_marker["wrist_ft_tool_link:1"]["rms_position_mm"] <= 3.73  # FIGAROH on marker 1


def test_recalibrating_tiago_changes_nothing():
    """Without a prior the fit is a fixed point of the data alone (a prior centred on each nominal
    would pull the second fit towards the first's result, by design)."""
    model = load_model(
        str(real_data.DATA / "tiago" / "tiago_48_schunk.urdf"), ["wrist_ft_tool_link"]
    )
    fit = read_csv(
        real_data.TIAGO_FIT, CsvOptions(prismatic_joints=["torso_lift_joint"], markers=["1"])
    )
    held_out = read_csv(
        real_data.TIAGO_VALIDATE, CsvOptions(prismatic_joints=["torso_lift_joint"], markers=["1"])
    )
    options = IdentifyOptions(noise_m=1e-3, prior=False)
    first = identify(Problem(model, fit, error_layout(model, tool=False)), options)
    calibrated = from_urdf_text(
        export_urdf(model, first.fit.calibrated, first.fit.layout), model.frames
    )
    again = identify(Problem(calibrated, fit, error_layout(calibrated, tool=False)), options)
    lo, hi = model.joint_limits()
    q = np.random.default_rng(0).uniform(lo, hi, (200, model.n_joints))
    gap = np.linalg.norm(
        first.fit.calibrated.frame_placements(q)[:, :3, 3]
        - again.fit.calibrated.frame_placements(q)[:, :3, 3],
        axis=1,
    )
    assert gap.max() < 1e-6 and again.statistics.n_identifiable == first.statistics.n_identifiable
    one = evaluate(
        first.fit.calibrated, held_out, registration=first.registration.fitted
    ).rms_position_m
    two = evaluate(
        again.fit.calibrated, held_out, registration=again.registration.fitted
    ).rms_position_m
    assert abs(two - one) < 0.01 * one
