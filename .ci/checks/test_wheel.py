"""The wheel: built from the checkout (pip fetches hatchling from the index for the isolated
build), it carries the module catalog and the subpackages, and an unpacked copy works alone."""

import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import modcal_pin

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
MODULES = ("Lr1", "Lr2", "Lc1", "Lc2", "Lp1", "Lp2")
CONNECTORS = tuple(f"J{k}{s}" for k in "rpv" for s in "123")


def build_wheel(folder: Path) -> Path:
    command = [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w"]
    build = subprocess.run([*command, str(folder)], capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    (wheel,) = folder.glob("modcal_pin-*.whl")
    return wheel


def test_templates_ship_inside_the_wheel_and_are_found_there(tmp_path):
    wheel = build_wheel(tmp_path / "dist")
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        archive.extractall(tmp_path / "site")
    shipped = {n.rsplit("/", 1)[1] for n in names if n.startswith("modcal_pin/urdf_templates/")}
    assert {f"{t}.yaml" for t in MODULES + CONNECTORS} | {"README.md"} <= shipped
    assert not any(n.startswith("urdf_templates/") for n in names)
    assert "modcal_pin/py.typed" in names  # typed
    assert "modcal_pin/view/scene.py" in names  # subpackages shipped
    metadata = next(n for n in names if n.endswith(".dist-info/METADATA"))
    version = next(
        line.split(":", 1)[1].strip()
        for line in (tmp_path / "site" / metadata).read_text().splitlines()
        if line.startswith("Version:")
    )
    assert version == modcal_pin.__version__  # one source for the version
    # import the unpacked wheel (not the editable checkout) and compile an example with its catalog
    script = textwrap.dedent(f"""
        import modcal_pin, pathlib
        from modcal_pin.assembly.catalog import default_catalog_dir, load_catalog
        from modcal_pin.assembly.compiler import aim_to_urdf
        site = pathlib.Path({str(tmp_path / "site")!r}).resolve()
        assert pathlib.Path(modcal_pin.__file__).resolve().is_relative_to(site), modcal_pin.__file__
        folder = pathlib.Path(str(default_catalog_dir())).resolve()
        assert folder == site / "modcal_pin" / "urdf_templates", folder
        assert len(load_catalog().modules) == 6
        print(aim_to_urdf({str(EXAMPLES / "paper_scara.yaml")!r}).leaf_frames)
    """)
    run = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env={"PYTHONPATH": str(tmp_path / "site"), "PATH": "/usr/bin:/bin"},
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "v6_ee" in run.stdout
