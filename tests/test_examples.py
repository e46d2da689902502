"""The example scripts run and say what they promise."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # the example scripts, each run end to end in a child process

EXAMPLES = Path(__file__).parent.parent / "examples"


def test_calibrate_ur10_example(tmp_path):
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / "calibrate_ur10.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    errors = dict(re.findall(r"held-out RMS position error, (\w+).*: ([\d.]+) mm", done.stdout))
    assert (
        float(errors["calibrated"]) < 1.1 * float(errors["true"]) < 0.05 * float(errors["nominal"])
    )
    assert (tmp_path / "calibrated.urdf").read_text().startswith("<?xml")


def test_paper_reproduction_example():
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / "paper_reproduction.py")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("rank 10 of") == 2 and "rank 18 of 24, 4 iterations" in done.stdout
    gains = [int(g) for g in re.findall(r"\(x(\d+)\)", done.stdout)]
    assert len(gains) == 4 and min(gains) > 100
    assert "joint1.dx + joint2.dy; joint1.rx + 0.3125*joint2.dx + joint2.ry" in done.stdout


def test_registration_figures_example():
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / "registration_figures.py")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    gaps = [float(g) for g in re.findall(r"calibrated FK differs by ([\d.e+-]+) um", done.stdout)]
    assert len(gaps) == 2 and max(gaps) < 1.0
    assert (
        "calibrating the calibrated URDF again" in done.stdout
        and "5 poses: 5 measurements give" in done.stdout
    )


def test_real_data_example_prints_one_json_line_per_protocol():
    import json

    done = subprocess.run(
        [sys.executable, str(EXAMPLES / "real_data.py"), "tiago", "talos"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    assert [line["protocol"] for line in lines] == ["tiago", "talos"]
    assert all(
        {"n_parameters", "n_identifiable", "calibration", "held_out", "time_s"} <= set(line)
        for line in lines
    )


def test_the_readme_output_blocks_are_what_the_commands_print():
    """Every marked output block of the README, against a fresh run of its command (timings aside)."""
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / "readme_figures.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
