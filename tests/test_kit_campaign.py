"""The kit campaign of examples/kit, end to end through the commands: a kit calibrated from eight
measured orders predicts a ninth never measured to its noise floor; three orders cannot, and say so."""

import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "kit"
sys.path.insert(0, str(EXAMPLE))
import campaign  # noqa: E402

pytestmark = pytest.mark.slow  # kit campaigns fitted end to end through the command line


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    out = tmp_path_factory.mktemp("kit")
    campaign.simulate_campaign(out)
    campaign.modcal("aim2urdf", EXAMPLE / "order9.yaml", "-o", out / "order9_nominal.urdf")
    return out


def test_eight_orders_predict_the_ninth_to_its_noise_floor(measured, capsys):
    capsys.readouterr()
    kit = campaign.calibrate(measured, 8)["kit"]
    err = capsys.readouterr().err
    assert "predictable" not in err, err
    floor = campaign.held_out(measured / "order9_truth.urdf", measured)
    nominal = campaign.held_out(measured / "order9_nominal.urdf", measured)
    assert kit.rms_position_m < 1.5 * floor.rms_position_m
    assert kit.rms_orientation_rad < 1.5 * floor.rms_orientation_rad
    assert nominal.rms_position_m > 10 * kit.rms_position_m


def test_three_orders_are_reported_not_predictable(measured, capsys):
    capsys.readouterr()
    campaign.calibrate(measured, 3)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "predictable" in line]
    assert len(lines) == 1 and lines[0].startswith("modcal: warning: order9 is not predictable")
    assert "predicted position std of its measured frames is" in lines[0]
    assert "(free direction)" in lines[0] and "to 0.1 mm" in lines[0]


def test_a_starting_kit_adds_one_more_assembly(measured, capsys):
    """Orders 1-5, then order 6 on its own with --kit: the same prediction as the six fitted at once."""
    campaign.calibrate(measured, 5)
    campaign.modcal(
        "calibrate-kit",
        "--assembly",
        EXAMPLE / "order6.yaml",
        measured / "order6.csv",
        "--kit",
        measured / "kit5.yaml",
        "--known-marker",
        *campaign.NOISE,
        *campaign.TOLERANCES,
        "-o",
        measured / "kit5_6.yaml",
        "--report",
        measured / "kit5_6.json",
    )
    capsys.readouterr()
    campaign.modcal(
        "aim2urdf",
        EXAMPLE / "order9.yaml",
        *campaign.TOLERANCES,
        "--kit",
        measured / "kit5_6.yaml",
        "-o",
        measured / "order9_kit5_6.urdf",
    )
    assert "predictable" not in capsys.readouterr().err
    together = campaign.calibrate(measured, 6)["kit"]
    added = campaign.held_out(measured / "order9_kit5_6.urdf", measured)
    assert added.rms_position_m == pytest.approx(together.rms_position_m, rel=0.05)
