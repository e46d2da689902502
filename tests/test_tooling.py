"""The code keeps its sizes (no module past 400 lines, no function past 60) and annotates its public
API (ruff, mypy and the wheel build run in .ci/run, outside the test suite)."""

import ast
from pathlib import Path

ROOT = Path(__file__).parent.parent
PACKAGE = ROOT / "modcal_pin"


# Modules whose annotations are still being finished elsewhere; each must still lack one (the test
# says so when it no longer does, so the entry is removed rather than forgotten).
def test_no_file_past_400_lines_and_no_function_past_60():
    long_files, long_functions = [], []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        if text.count("\n") > 400:
            long_files.append(f"{path.relative_to(ROOT)} ({text.count(chr(10))} lines)")
        for node in ast.walk(ast.parse(text)):
            if (
                isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
                and node.end_lineno - node.lineno + 1 > 60
            ):
                long_functions.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert not long_files and not long_functions, (long_files, long_functions)


def _is_public(name: str) -> bool:
    return not name.startswith("_") or (name.startswith("__") and name.endswith("__"))


def _unannotated(function: ast.FunctionDef | ast.AsyncFunctionDef, method: bool) -> list[str]:
    """What ``function`` leaves unannotated: parameter names (``*args``, ``**kwargs`` starred) and
    ``-> return``. A method's first parameter (self or cls) needs none, nor ``__init__``'s
    return."""
    arguments = function.args
    positional = arguments.posonlyargs + arguments.args
    is_static = any(
        isinstance(d, ast.Name) and d.id == "staticmethod" for d in function.decorator_list
    )
    if method and not is_static and positional:
        positional = positional[1:]
    missing = [a.arg for a in positional + arguments.kwonlyargs if a.annotation is None]
    for star, extra in (("*", arguments.vararg), ("**", arguments.kwarg)):
        if extra is not None and extra.annotation is None:
            missing.append(star + extra.arg)
    if function.returns is None and function.name != "__init__":
        missing.append("-> return")
    return missing


def _public_functions(tree: ast.AST, prefix: str = "", method: bool = False):
    """(qualified name, node) of the public functions and methods at module or class level, down
    through public classes (functions nested in functions are private to them)."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            yield from _public_functions(node, f"{prefix}{node.name}.", method=True)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _is_public(node.name):
            yield prefix + node.name, node, method


def test_every_public_function_and_method_is_annotated():
    lacking = []
    for path in sorted(PACKAGE.rglob("*.py")):
        relative = path.relative_to(ROOT).as_posix()
        lacking += [
            f"{relative}:{node.lineno} {name}: {', '.join(missing)}"
            for name, node, method in _public_functions(ast.parse(path.read_text()))
            if (missing := _unannotated(node, method))
        ]
    assert not lacking, "public functions lacking annotations:\n" + "\n".join(lacking)


def test_the_annotation_check_sees_what_is_missing():
    source = """
def f(a, b: int, *rest, key=1, **options): ...
def g(a: int) -> int: ...
def _private(a): ...
class C:
    def __init__(self, x: int): ...
    def __eq__(self, other): ...
    @staticmethod
    def s(x: int): ...
    def _helper(self, y): ...
class _Hidden:
    def h(self, z): ...
"""
    found = {
        name: _unannotated(node, method)
        for name, node, method in _public_functions(ast.parse(source))
    }
    assert found == {
        "f": ["a", "key", "*rest", "**options", "-> return"],
        "g": [],
        "C.__init__": [],
        "C.__eq__": ["other", "-> return"],
        "C.s": ["-> return"],
    }
