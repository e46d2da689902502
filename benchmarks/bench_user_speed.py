"""The speed a command-line user gets (issue 23): every figure against its target, in one run.
Prints tables; asserts nothing.

* UR10 (the data of bench_vs_figaroh.py, known base and marker): FIGAROH 1.0.2's LM + set-up
  over modcal_pin's ``time_s`` in a fresh process (taken in turn, best of each); that fresh
  ``time_s`` over the warm one (the same process, later calls); the process wall of
  ``modcal calibrate``.
* Panda, 10,000 full poses (bench_scaling.py's case): ``time_s`` over the Pinocchio floor (each
  the best of 5, in turn), warm and in a fresh process (the warm ratio times the fresh process's
  first call over its later ones); 100,000 full poses: time and peak memory (``--skip-100k``).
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
    FreshAndWarm,
    calibrate_command,
    fresh_and_warm,
    help_imports,
    startup_walls,
)

from modcal_pin import load_model, write_csv

ROOT = Path(__file__).resolve().parent.parent


def ur10(out: Path, repeats: int) -> list[tuple[str, str, str, bool | None]]:
    """FIGAROH and modcal_pin's fresh processes in turn, ``repeats`` times: best of each side."""
    model, _, fit, _, files, _ = versus.ur10_data(out)
    case = {"robot": "ur10", "tool": "tool0", "csv": files["calibration"], "known": True}
    case |= versus.UR10_NOISE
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
    fresh, warm, figaroh = [], [], []
    for _ in range(repeats):
        runs = fresh_and_warm(case, processes=2)
        fresh += runs.fresh
        warm += runs.warm
        run = versus.figaroh_or_reason(
            versus.run_figaroh, model.source, config, True, std, files["figaroh_held_out"]
        )
        figaroh.append(run["setup_s"] + run["lm_s"] if isinstance(run, dict) else run)
    runs = FreshAndWarm(fresh, warm)
    command = calibrate_command(case)
    print(
        f"UR10, {len(fit)} full poses, known base and marker: time_s fresh "
        f"{', '.join(f'{t * 1e3:.1f}' for t in runs.fresh)} ms, warm (the same processes' later "
        f"calls) {', '.join(f'{t * 1e3:.1f}' for t in runs.warm)} ms; modcal calibrate: process "
        f"wall best {min(command.walls):.3f} s, its time_s median "
        f"{statistics.median(command.time_s) * 1e3:.1f} ms"
    )
    rows = [
        ("UR10 fresh / warm time_s", "<= 1.3", f"{runs.ratio:.2f}", runs.ratio <= 1.3),
        ("UR10 modcal calibrate process wall", "", f"{min(command.walls):.3f} s", None),
    ]
    if all(isinstance(t, float) for t in figaroh):
        ratio = min(figaroh) / min(runs.fresh)
        print(f"FIGAROH LM + set-up: {', '.join(f'{t:.3f}' for t in figaroh)} s")
        rows.insert(0, ("FIGAROH LM + set-up / fresh time_s", ">= 60", f"{ratio:.0f}", ratio >= 60))
    else:
        rows.insert(0, ("FIGAROH LM + set-up / fresh time_s", ">= 60", str(figaroh[0]), None))
    return rows


def panda(out: Path, large: bool) -> list[tuple[str, str, str, bool | None]]:
    model = load_model("panda", ["panda_hand_tcp"])
    values, data = scaling.simulated(model, 10_000, "pose")
    figures = scaling.measure_case(model, values, data, repeats=5)
    csv = out / "panda_10000.csv"
    write_csv(csv, data)
    case = {"robot": "panda", "tool": "panda_hand_tcp", "csv": csv, "known": True}
    runs = fresh_and_warm(case | {"noise_m": scaling.NOISE_M, "noise_rad": scaling.NOISE_RAD}, 3, 3)
    fresh_x = runs.ratio * figures["x_floor"]  # fresh / warm in the same process, times warm's
    print(
        f"Panda, 10,000 full poses: time_s {figures['time_s']:.3f} s warm (best of 5), fresh "
        f"{statistics.median(runs.fresh):.3f} s ({runs.ratio:.2f}x the same processes' later "
        f"calls); floor {figures['floor_s']:.3f} s "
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
    parser.add_argument(
        "--repeats", type=int, default=3, help="FIGAROH runs and pairs of fresh processes, in turn"
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if not (args.out / ".gitignore").exists():
        (args.out / ".gitignore").write_text("# written by the benchmarks\n*\n")
    rows = ur10(args.out, args.repeats) + panda(args.out, not args.skip_100k) + startup()
    width = max(len(r[0]) for r in rows)
    print(f"\n{'figure':<{width}}  {'target':>13}  {'measured':>28}  met")
    for name, target, measured, met in rows:
        verdict = "-" if met is None else ("yes" if met else "NO")
        print(f"{name:<{width}}  {target:>13}  {measured:>28}  {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
