"""Lazy start-up: ``import modcal_pin``, ``modcal --help`` and every command's ``--help`` load none
of the heavy dependencies (their cost is measured in benchmarks/bench_scaling.py)."""

import ast
import subprocess
import sys
import textwrap

HEAVY = ("numpy", "pinocchio", "scipy", "meshcat", "matplotlib", "yaml", "lxml")


def loaded_after(code: str) -> list[str]:
    """The heavy modules a fresh interpreter holds after running ``code``."""
    script = textwrap.dedent(code) + f"\nprint([m for m in {HEAVY!r} if m in sys.modules])\n"
    done = subprocess.run(
        [sys.executable, "-c", "import sys\n" + script], capture_output=True, text=True, check=True
    )
    return ast.literal_eval(done.stdout.strip().splitlines()[-1])


def test_importing_the_package_loads_no_heavy_dependency():
    assert loaded_after("import modcal_pin") == []
    assert "numpy" in loaded_after("from modcal_pin import identify")  # the API is there on use


def test_help_of_every_command_loads_no_heavy_dependency():
    loaded = loaded_after(
        """
        import contextlib, io
        from modcal_pin.cli import main
        from modcal_pin.cli.entry import COMMANDS
        for argv in [["--help"], *[[name, "--help"] for name in COMMANDS]]:
            with contextlib.redirect_stdout(io.StringIO()) as out:
                assert main(argv) == 0, argv
            assert "usage: modcal" in out.getvalue(), argv
        """
    )
    assert loaded == []


def test_a_usage_error_loads_no_heavy_dependency():
    loaded = loaded_after(
        """
        import contextlib, io
        from modcal_pin.cli import main
        with contextlib.redirect_stderr(io.StringIO()):
            assert main(["calibrate", "--no-such-flag"]) == 2
        """
    )
    assert loaded == []
