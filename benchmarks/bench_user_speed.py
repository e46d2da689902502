"""The speed a command-line user gets (issue 23): every figure against its target, in one run.
Prints tables; asserts nothing.

* UR10 (the data of bench_vs_figaroh.py, known base and marker): FIGAROH 1.0.2's LM + set-up
  over modcal_pin's ``time_s`` in a fresh process; that fresh ``time_s`` over the warm one (the
  same process, later calls); the process wall of ``modcal calibrate``.
* Panda, 10,000 full poses (bench_scaling.py's case): ``time_s`` over the Pinocchio floor, warm
  and in a fresh process; 100,000 full poses: time and peak memory (``--skip-100k`` drops it).
* Start-up: ``import modcal_pin`` and ``from modcal_pin import identify`` over
  ``import pinocchio, numpy``; ``modcal --help`` over both, and what it imports.

    python benchmarks/bench_user_speed.py                 # about 2 minutes
    python benchmarks/bench_user_speed.py --skip-100k     # under a minute

Ratios are taken within one run (the machine's load of the moment cancels); a wall time is the
best of several processes, a ``time_s`` the median. Children run with the bytecode cache on
(fresh_process.py).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import bench_scaling as scaling
import bench_vs_figaroh as versus
from fresh_process import (
    calibrate_command,
    fresh_and_warm,
    help_imports,
    startup_walls,
)

from modcal_pin import load_model, write_csv

ROOT = Path(__file__).resolve().parent.parent


def ur10(out: Path, figaroh_repeats: int) -> list[tuple[str, str, str, bool | None]]:
    model, _, fit, _, files, _ = versus.ur10_data(out)
    case = {"robot": "ur10", "tool": "tool0", "csv": files["calibration"], "known": True}
    case |= versus.UR10_NOISE
    runs = fresh_and_warm(case)
    command = calibrate_command(case)
    std = {"position": case["noise_m"], "orientation": case["noise_rad"]}
    config = versus.figaroh_config(
        out / "figaroh_ur10_known_base.yaml",
        "ur10",
        "tool0",
        "wrist_3_joint",
        [True] * 6,
        files["figaroh_calibration"],
        len(fit),
    )
    figaroh = versus.figaroh_or_reason(
        versus.repeat_figaroh,
        figaroh_repeats,
        model.source,
        config,
        True,
        std,
        files["figaroh_held_out"],
    )
    fresh, warm = statistics.median(runs.fresh), statistics.median(runs.warm)
    print(
        f"UR10, {len(fit)} full poses, known base and marker: time_s fresh "
        f"{', '.join(f'{t * 1e3:.1f}' for t in runs.fresh)} ms (median {fresh * 1e3:.1f}), warm "
        f"{', '.join(f'{t * 1e3:.1f}' for t in runs.warm)} ms (median {warm * 1e3:.1f}); "
        f"modcal calibrate: process wall best {min(command.walls):.3f} s, its time_s median "
        f"{statistics.median(command.time_s) * 1e3:.1f} ms"
    )
    rows = [
        ("UR10 fresh / warm time_s", "<= 1.3", f"{runs.ratio:.2f}", runs.ratio <= 1.3),
        ("UR10 modcal calibrate process wall", "", f"{min(command.walls):.3f} s", None),
    ]
    if isinstance(figaroh, dict):
        total = figaroh["setup_s"] + figaroh["lm_s"]
        ratio = total / fresh
        print(f"FIGAROH LM + set-up: {total:.3f} s (median of {figaroh_repeats})")
        rows.insert(0, ("FIGAROH LM + set-up / fresh time_s", ">= 60", f"{ratio:.0f}", ratio >= 60))
    else:
        rows.insert(0, ("FIGAROH LM + set-up / fresh time_s", ">= 60", str(figaroh), None))
    return rows


def panda(out: Path, large: bool) -> list[tuple[str, str, str, bool | None]]:
    model = load_model("panda", ["panda_hand_tcp"])
    values, data = scaling.simulated(model, 10_000, "pose")
    figures = scaling.measure_case(model, values, data, repeats=5)
    csv = out / "panda_10000.csv"
    write_csv(csv, data)
    case = {"robot": "panda", "tool": "panda_hand_tcp", "csv": csv, "known": True}
    runs = fresh_and_warm(case | {"noise_m": scaling.NOISE_M, "noise_rad": scaling.NOISE_RAD}, 3, 3)
    fresh_x = statistics.median(runs.fresh) / figures["floor_s"]
    print(
        f"Panda, 10,000 full poses: time_s {figures['time_s']:.3f} s warm (best of 5), fresh "
        f"{statistics.median(runs.fresh):.3f} s; floor {figures['floor_s']:.3f} s "
        f"({figures['iterations']} iterations); peak {figures['peak_mb']:.0f} MB"
    )
    x = figures["x_floor"]
    rows = [
        ("Panda 10,000 full poses / floor (warm)", "<= 2", f"{x:.2f}", x <= 2.0),
        ("Panda 10,000 full poses / floor (fresh)", "<= 2", f"{fresh_x:.2f}", fresh_x <= 2.0),
    ]
    if large:
        values, data = scaling.simulated(model, 100_000, "pose")
        big = scaling.measure_case(model, values, data, repeats=1)
        fits = big["time_s"] < 5.0 and big["peak_mb"] < 1024
        shown = f"{big['time_s']:.2f} s, {big['peak_mb'] / 1024:.2f} GB ({big['x_floor']:.1f}x)"
        rows.append(("Panda 100,000 full poses", "< 5 s, < 1 GB", shown, fits))
    return rows


def startup() -> list[tuple[str, str, str, bool | None]]:
    walls = startup_walls()
    print(
        "start-up, best of 15 process walls: "
        + ", ".join(f"{k} {v:.3f} s" for k, v in walls.items())
    )
    base = walls["import pinocchio, numpy"]
    lazy, used = walls["import modcal_pin"], walls["from modcal_pin import identify"]
    help_s, loaded = walls["modcal --help"], help_imports()
    return [
        (
            "import modcal_pin / import pinocchio, numpy",
            "<= 1.3",
            f"{lazy / base:.2f}",
            lazy <= 1.3 * base,
        ),
        (
            "from modcal_pin import identify / the same",
            "<= 1.3",
            f"{used / base:.2f}",
            used <= 1.3 * base,
        ),
        (
            "modcal --help / from modcal_pin import identify",
            "<= 0.5",
            f"{help_s / used:.2f}",
            help_s <= 0.5 * used,
        ),
        (
            "modcal --help / import modcal_pin (lazy)",
            "<= 0.5",
            f"{help_s / lazy:.2f}",
            help_s <= 0.5 * lazy,
        ),
        ("modcal --help imports", "none", ", ".join(loaded) or "none", not loaded),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out")
    parser.add_argument("--skip-100k", action="store_true", help="no 100,000-pose Panda case")
    parser.add_argument("--figaroh-repeats", type=int, default=3)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if not (args.out / ".gitignore").exists():
        (args.out / ".gitignore").write_text("# written by the benchmarks\n*\n")
    rows = ur10(args.out, args.figaroh_repeats) + panda(args.out, not args.skip_100k) + startup()
    width = max(len(r[0]) for r in rows)
    print(f"\n{'figure':<{width}}  {'target':>13}  {'measured':>28}  met")
    for name, target, measured, met in rows:
        verdict = "-" if met is None else ("yes" if met else "NO")
        print(f"{name:<{width}}  {target:>13}  {measured:>28}  {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
