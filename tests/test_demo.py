"""modcal demo and modcal view: the main job end to end, and the README's promise."""

import json
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from test_viz import ghost_like, pixels

from modcal_pin.assembly.aim_files import load_assembly
from modcal_pin.assembly.compiler import compile_assembly
from modcal_pin.cli import main
from modcal_pin.cli.demo import PAPER_SCARA

ROOT = Path(__file__).parent.parent
HAS_CHROMIUM = shutil.which("chromium") is not None or Path("/usr/bin/chromium").exists()


def test_embedded_scara_is_the_example_file():
    embedded = compile_assembly(load_assembly(PAPER_SCARA)).urdf
    assert embedded == compile_assembly(load_assembly(ROOT / "examples" / "paper_scara.yaml")).urdf


@pytest.mark.skipif(not HAS_CHROMIUM, reason="Chromium is not installed (apt-get install chromium)")
@pytest.mark.slow
def test_demo_writes_everything_and_the_png_shows_robot_and_ghost(tmp_path, capsys):
    started = time.perf_counter()
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 0
    elapsed = time.perf_counter() - started
    out = capsys.readouterr().out
    assert elapsed < 30
    for name in (
        "scara.urdf",
        "truth.urdf",
        "calibrated.urdf",
        "data.csv",
        "valid.csv",
        "report.json",
        "overlay.yaml",
        "view.html",
        "view.png",
    ):
        assert (tmp_path / "demo" / name).stat().st_size > 0, name
    assert "20 of 30 parameters identifiable" in out
    held_out = re.search(
        r"held-out poses:\s+([\d.]+) mm -> ([\d.]+) mm \(noise floor ([\d.]+) mm\)", out
    )
    before, after, floor = map(float, held_out.groups())
    assert after < 1.1 * floor and before > 100 * after
    report = json.loads((tmp_path / "demo" / "report.json").read_text())
    assert report["converged"] and report["calibration_hash"].startswith("calib_")
    image = pixels((tmp_path / "demo" / "view.png").read_bytes())
    background = np.all(image > 245, axis=2)
    assert (~background).mean() > 0.15  # the robot fills a good part of the picture
    assert ghost_like(image).sum() > 2000  # and its orange ghost is visible
    html = (tmp_path / "demo" / "view.html").read_text()
    assert not re.search(r"""(src|href)\\s*=\\s*["']https?://""", html)


def test_demo_without_png(tmp_path, capsys, monkeypatch):
    assert main(["demo", "--out", str(tmp_path / "a"), "--no-png", "--seed", "3"]) == 0
    assert not (tmp_path / "a" / "view.png").exists() and (tmp_path / "a" / "view.html").exists()
    monkeypatch.setenv("PATH", str(tmp_path))  # no Chromium to be found
    monkeypatch.setattr("modcal_pin.view.chromium.CHROMIUM_FALLBACK", str(tmp_path / "none"))
    assert main(["demo", "--out", str(tmp_path / "b")]) == 0  # the default skips the PNG, says why
    assert (
        "Chromium is not installed" in capsys.readouterr().err
        and not (tmp_path / "b" / "view.png").exists()
    )
    assert main(["demo", "--out", str(tmp_path / "c"), "--png"]) == 1
    assert "apt-get install chromium" in capsys.readouterr().err


@pytest.fixture(scope="module")
def demo_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(folder), "--no-png"]) == 0
    return folder


@pytest.mark.slow
def test_view_writes_html_and_png(demo_files, tmp_path, capsys):
    argv = [
        "view",
        str(demo_files / "scara.urdf"),
        "--tool",
        "v6_ee",
        "--calibrated",
        str(demo_files / "calibrated.urdf"),
        "--data",
        str(demo_files / "data.csv"),
        "--html",
        str(tmp_path / "v.html"),
    ]
    if HAS_CHROMIUM:
        argv += ["--png", str(tmp_path / "v.png"), "--width", "640", "--height", "480"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "ghost exaggerated" in out and "30 points" in out
    assert (tmp_path / "v.html").stat().st_size > 1000
    if HAS_CHROMIUM:
        assert pixels((tmp_path / "v.png").read_bytes()).shape[:2] == (480, 640)


def test_live_view_starts_and_stops(demo_files, capsys):
    assert main(["view", str(demo_files / "scara.urdf"), "--serve-for", "0.2"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"meshcat view at http://127\.0\.0\.1:\d+/static/", out) and "stopped" in out


def test_view_bad_input(demo_files, capsys):
    assert (
        main(["view", str(demo_files / "scara.urdf"), "--configuration", "1,a", "--html", "x.html"])
        == 1
    )
    assert "comma-separated numbers" in capsys.readouterr().err
    assert (
        main(["view", str(demo_files / "scara.urdf"), "--configuration", "1,2", "--html", "x.html"])
        == 1
    )
    assert "4 chain joints" in capsys.readouterr().err


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## The two commands.*?```sh\n(.*?)```", text, re.S).group(1)
    return [line for line in block.splitlines() if line.strip() and not line.startswith("#")]


def test_ci_runs_the_readme_commands():
    """CI runs the README's test command verbatim, and its demo command in a fresh copy
    (.ci/checks/test_readme_demo.py: installing from the index is not for the test suite)."""
    commands = readme_commands()
    assert len(commands) == 2 and "modcal demo" in commands[0] and "pytest" in commands[1]
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[1] in ci and ".ci/checks" in ci
    assert "readme_commands()[0]" in (ROOT / ".ci" / "checks" / "test_readme_demo.py").read_text()
