"""What a command-line user gets: an identification in a fresh process beside the same call warm,
the process wall of ``modcal calibrate``, and the start-up times. Used by the benchmarks; prints
nothing itself.

Every child runs with Python's bytecode cache on (``PYTHONDONTWRITEBYTECODE`` removed), as an
installed package runs, after one run that writes the cache: otherwise each child would compile
modcal_pin's sources again and the start-up figures would measure the compiler. ``python -P -c``
keeps the working folder off the children's path, so ``PYTHONPATH`` at another copy of the
package (the benchmark of an older commit) is what they import, wherever the script runs from.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

PYTHON = sys.executable
MODCAL = str(Path(PYTHON).parent / "modcal")

# one identification per call, the first in a fresh interpreter; prints the calls' time_s
_IDENTIFY = """
import json, sys
from modcal_pin import IdentifyOptions, Problem, error_layout, identify, load_model, read_csv
robot, tool, csv, known, noise_m, noise_rad, calls = json.loads(sys.argv[1])
model, data = load_model(robot, [tool]), read_csv(csv)
layout = error_layout(model) if known else error_layout(model, tool=False)
problem = Problem(model, data, layout, known_base=known, known_marker=known)
options = IdentifyOptions(noise_m=noise_m, noise_rad=noise_rad)
times = [identify(problem, options).convergence.time_s for _ in range(calls)]
print(json.dumps(times))
"""


def child_env() -> dict[str, str]:
    """The environment of the children: this one with the bytecode cache allowed."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _run(argv: list[str]) -> tuple[float, str]:
    """Wall time [s] and stdout of one child process."""
    started = time.perf_counter()
    done = subprocess.run(argv, check=True, capture_output=True, text=True, env=child_env())
    return time.perf_counter() - started, done.stdout


@dataclass(frozen=True)
class FreshAndWarm:
    """``time_s`` of the first identification in each of several fresh processes (``fresh``) and
    the median of the later calls in each (``warm``) [s]; ``ratio``: the median over the
    processes of first / warm (each process compared with itself, so the load of the moment
    cancels)."""

    fresh: list[float]
    warm: list[float]

    @property
    def ratio(self) -> float:
        return statistics.median(f / w for f, w in zip(self.fresh, self.warm))


def fresh_and_warm(case: dict, processes: int = 5, calls: int = 6) -> FreshAndWarm:
    """identify() in ``processes`` fresh interpreters, ``calls`` times each. ``case``: robot, tool,
    csv (path), known (base and marker known), noise_m, noise_rad."""
    argument = json.dumps(
        [
            case["robot"],
            case["tool"],
            str(case["csv"]),
            case["known"],
            case["noise_m"],
            case["noise_rad"],
            calls,
        ]
    )
    _run([PYTHON, "-P", "-c", _IDENTIFY, argument])  # writes the bytecode cache
    fresh, warm = [], []
    for _ in range(processes):
        times = json.loads(_run([PYTHON, "-P", "-c", _IDENTIFY, argument])[1].splitlines()[-1])
        fresh.append(times[0])
        warm.append(statistics.median(times[1:]))
    return FreshAndWarm(fresh, warm)


@dataclass(frozen=True)
class CommandRun:
    """``modcal calibrate`` as a user runs it: the process walls and the reports' ``time_s`` [s]."""

    walls: list[float]
    time_s: list[float]


def calibrate_command(case: dict, runs: int = 5) -> CommandRun:
    """``modcal calibrate ROBOT DATA --tool T [--known-base --known-marker] --noise-mm/-mrad``
    with ``-o`` and ``--report`` into a temporary folder, ``runs`` times (after one that writes the
    bytecode cache)."""
    walls, times = [], []
    with tempfile.TemporaryDirectory() as folder:
        report = Path(folder) / "report.json"
        argv = [MODCAL, "calibrate", case["robot"], str(case["csv"]), "--tool", case["tool"]]
        argv += ["--known-base", "--known-marker"] if case["known"] else []
        argv += ["--noise-mm", repr(case["noise_m"] * 1e3), "--noise-mrad"]
        argv += [repr(case["noise_rad"] * 1e3), "-o", str(Path(folder) / "calibrated.urdf")]
        argv += ["--report", str(report)]
        _run(argv)
        for _ in range(runs):
            walls.append(_run(argv)[0])
            times.append(json.loads(report.read_text())["time_s"])
    return CommandRun(walls, times)


STARTUP = {
    "python -c pass": [PYTHON, "-P", "-c", "pass"],
    "import pinocchio, numpy": [PYTHON, "-P", "-c", "import pinocchio, numpy"],
    "import modcal_pin": [PYTHON, "-P", "-c", "import modcal_pin"],
    "from modcal_pin import identify": [PYTHON, "-P", "-c", "from modcal_pin import identify"],
    "modcal --help": [MODCAL, "--help"],
    "modcal calibrate --help": [MODCAL, "calibrate", "--help"],
}
HEAVY = ("numpy", "pinocchio", "scipy", "meshcat")
_HELP_IMPORTS = f"""
import contextlib, io, sys
from modcal_pin.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    main(["--help"])
print(",".join(m for m in {HEAVY!r} if m in sys.modules))
"""


def startup_walls(repeats: int = 15) -> dict[str, float]:
    """The best of ``repeats`` process walls [s] of each :data:`STARTUP` command, taken in turn
    (so a burst of load on the machine touches all of them alike)."""
    for argv in STARTUP.values():
        _run(argv)  # bytecode cache
    best = {name: float("inf") for name in STARTUP}
    for _ in range(repeats):
        for name, argv in STARTUP.items():
            best[name] = min(best[name], _run(argv)[0])
    return best


def help_imports() -> list[str]:
    """Which of numpy, pinocchio, scipy and meshcat ``modcal --help`` has imported."""
    return [m for m in _run([PYTHON, "-P", "-c", _HELP_IMPORTS])[1].strip().split(",") if m]
