"""The code keeps its shape (DESIGN section 2): data flows one way, only the CLI prints."""

import ast
from pathlib import Path

import modcal_pin

PACKAGE = Path(modcal_pin.__file__).parent
# each module may import only modules to its left
ORDER = ["exceptions", "spatial", "testing", "files", "packages", "urdf", "catalog", "assembly", "aim",
         "assembly_urdf", "model", "errors", "measurements", "measurement_files", "registration", "kinematics", "simulate", "objective",
         "subspace", "diagnostics", "solver", "identify", "report", "export",
         "viz_geometry", "viz_framing", "viz", "processes", "chromium", "browser", "demo",
         "cli_parser", "cli"]


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            found.add((node.module or "").split(".")[0])
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("modcal_pin."):
            found.add(node.module.split(".")[1])
    return found


def test_every_module_is_placed_in_the_flow():
    modules = {p.stem for p in PACKAGE.glob("*.py")} - {"__init__", "__main__"}
    assert modules <= set(ORDER), sorted(modules - set(ORDER))


def test_imports_only_point_left():
    for path in PACKAGE.glob("*.py"):
        if path.stem in ("__init__", "__main__"):
            continue
        position = ORDER.index(path.stem)
        for name in imports_of(path):
            assert ORDER.index(name) < position, f"{path.stem} imports {name}"


def test_only_the_cli_prints():
    for path in PACKAGE.glob("*.py"):
        if path.stem == "cli":
            continue
        tree = ast.parse(path.read_text())
        calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "print"]
        assert not calls, f"{path.name} prints"
