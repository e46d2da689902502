"""The README's first command, run as written in a fresh copy of the committed project files: a new
virtual environment, the package and its dependencies installed from the index, the demo run."""

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## The two commands.*?```sh\n(.*?)```", text, re.S).group(1)
    return [line for line in block.splitlines() if line.strip() and not line.startswith("#")]


def test_readme_demo_command_works_on_a_fresh_copy(tmp_path):
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if shutil.which("git") is None or listed.returncode != 0 or not listed.stdout.strip():
        pytest.fail("CI runs on a git checkout: the fresh copy is made of the committed files")
    for name in listed.stdout.splitlines():
        source = ROOT / name
        if source.is_file():
            (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, tmp_path / name)
    command = readme_commands()[0]
    assert "modcal demo" in command
    done = subprocess.run(
        ["bash", "-c", command], cwd=tmp_path, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "parameters identifiable" in done.stdout
    assert (tmp_path / "demo" / "calibrated.urdf").exists()
