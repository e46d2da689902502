"""How an identification scales: time and peak memory against the number of poses (Panda, full
poses and positions) and against the number of modules (an AIM chain), beside the floor, and the
start-up times. Prints tables; asserts nothing.

The floor is what Pinocchio itself costs for the same work: one pass of forward kinematics plus
the frame Jacobian (``pin.forwardKinematics``, ``pin.updateFramePlacement``,
``pin.computeFrameJacobian``) over the same configurations, times the iterations the
identification used. Time is the identification's own ``time_s``. Each run times one
identification and then one floor pass, in turn, and both figures are the best of the runs (a
burst of load on the shared machine touches both sides alike); peak memory is the largest
numpy/Python allocation during one identification (``tracemalloc``). It ends with the Panda's
10,000 full poses as a command-line user gets them (a fresh process, ``modcal calibrate``) and
the start-up times (benchmarks/fresh_process.py).

    python benchmarks/bench_scaling.py            # about 2 minutes
    python benchmarks/bench_scaling.py --quick    # up to 10,000 poses and 16 modules
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pinocchio as pin
from fresh_process import calibrate_command, fresh_and_warm, help_imports, startup_walls

from modcal_pin import (
    IdentifyOptions,
    Problem,
    apply_errors,
    compile_assembly,
    error_layout,
    identify,
    load_assembly,
    random_configurations,
    random_errors,
    simulate_measurements,
    write_csv,
)
from modcal_pin.robot.loading import from_urdf_text, load_model

NOISE_M, NOISE_RAD = 5e-5, 1e-4
OPTIONS = IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD)


def floor_s(model, values: np.ndarray, repeats: int = 3) -> float:
    """One pass of Pinocchio FK and frame Jacobian over the configurations [s], median of
    ``repeats``."""
    pm, fid = model.pinocchio_model(), model.frame_ids[0]
    data = pm.createData()
    Q = model.configurations(values)
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        for q in Q:
            pin.forwardKinematics(pm, data, q)
            pin.updateFramePlacement(pm, data, fid)
            pin.computeFrameJacobian(pm, data, q, fid, pin.LOCAL)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def simulated(model, n: int, measure: str, seed: int = 0):
    rng = np.random.default_rng(seed)
    truth = apply_errors(
        model, random_errors(error_layout(model, offsets=True), rng, 1e-3, 1e-3, 1e-3)
    )
    values = random_configurations(model, n, rng)
    return values, simulate_measurements(truth, values, rng, measure, NOISE_M, NOISE_RAD)


def measure_case(model, values, data, repeats: int) -> dict:
    """Identification time, iterations, peak memory and the floor for one data set. Each repeat
    times one identification and then one floor pass, in turn, so a burst of load on the machine
    touches both; ``time_s`` and ``floor_s`` are the best of the repeats on each side (the median
    time is kept as ``median_s``)."""
    layout = error_layout(model)
    times, passes, result = [], [], None
    for _ in range(repeats):
        result = identify(Problem(model, data, layout, known_base=True, known_marker=True), OPTIONS)
        times.append(result.convergence.time_s)
        passes.append(floor_s(model, values, repeats=1))
    tracemalloc.start()
    identify(Problem(model, data, layout, known_base=True, known_marker=True), OPTIONS)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    floor = min(passes) * result.convergence.iterations
    return {
        "time_s": min(times),
        "median_s": statistics.median(times),
        "iterations": result.convergence.iterations,
        "peak_mb": peak / 2**20,
        "floor_s": floor,
        "x_floor": min(times) / floor,
        "parameters": result.statistics.full_layout.size,
    }


def exponent(sizes, times) -> float:
    """The growth exponent: the slope of log(time) against log(size)."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def print_table(title: str, key: str, rows: list[dict]) -> None:
    print(f"\n{title}")
    print(
        f"{key:>10} {'params':>7} {'iter':>5} {'time [s]':>10} {'floor [s]':>10} "
        f"{'x floor':>8} {'peak [MB]':>10}"
    )
    for row in rows:
        print(
            f"{row[key]:>10} {row['parameters']:>7} {row['iterations']:>5} {row['time_s']:>10.4f} "
            f"{row['floor_s']:>10.4f} {row['x_floor']:>8.2f} {row['peak_mb']:>10.1f}"
        )


def poses_scaling(sizes) -> None:
    model = load_model("panda", ["panda_hand_tcp"])
    for measure in ("pose", "position"):
        rows = []
        for n in sizes:
            values, data = simulated(model, n, measure)
            rows.append(
                {"poses": n, **measure_case(model, values, data, repeats=5 if n <= 10_000 else 3)}
            )
        print_table(
            f"Panda, {measure} data: time and memory against the number of poses", "poses", rows
        )
        large = [r for r in rows if r["poses"] >= 1000]
        counts = [r["poses"] for r in large]
        print(
            "growth exponent (>= 1,000 poses): time "
            f"{exponent(counts, [r['time_s'] for r in large]):.2f}, memory "
            f"{exponent(counts, [r['peak_mb'] for r in large]):.2f}"
        )


def chain(k: int) -> dict:
    """An AIM chain of ``k`` modules, Lr1 and Lc1 in turn, revolute connectors then fixed mounts."""
    modules = {f"m{i}": ("Lr1" if i % 2 == 0 else "Lc1") for i in range(k)}
    connections = []
    for i in range(k - 1):
        a, b = f"m{i}", f"m{i + 1}"
        ports = {a: "(z,x)", b: "(-z,x)"} if i % 2 == 0 else {a: "(y,z)", b: "(-x,-z)"}
        connections.append(
            {"name": f"j{i}", "type": "Jr1" if i % 2 == 0 else "Jv1", "ports": ports}
        )
    return {"name": f"chain{k}", "modules": modules, "connections": connections}


def modules_scaling(counts, poses: int = 1000) -> None:
    rows = []
    for k in counts:
        compiled = compile_assembly(load_assembly(chain(k)))
        model = from_urdf_text(compiled.urdf, compiled.leaf_frames)
        values, data = simulated(model, poses, "pose")
        rows.append({"modules": k, **measure_case(model, values, data, repeats=3)})
    print_table(
        f"AIM chains, {poses} full poses: time and memory against the number of modules",
        "modules",
        rows,
    )
    growth = exponent([r["parameters"] for r in rows], [r["time_s"] for r in rows])
    print(f"growth exponent in parameters: time {growth:.2f}")


def command_line(model, n: int = 10_000) -> None:
    """The Panda case of ``n`` full poses as a user runs it: the first identify() of fresh
    processes beside the later calls, and the process wall of ``modcal calibrate``."""
    _, data = simulated(model, n, "pose")
    with tempfile.TemporaryDirectory() as folder:
        csv = Path(folder) / "panda.csv"
        write_csv(csv, data)
        case = {"robot": "panda", "tool": "panda_hand_tcp", "csv": csv, "known": True}
        case |= {"noise_m": NOISE_M, "noise_rad": NOISE_RAD}
        runs, command = fresh_and_warm(case, 3, 3), calibrate_command(case, 3)
    print(f"\nPanda, {n} full poses, as a command-line user gets it")
    print(
        f"  time_s, first call of a fresh process: {statistics.median(runs.fresh):.3f} s "
        f"(median of {len(runs.fresh)}), {runs.ratio:.2f}x the later calls of the same process"
    )
    print(
        f"  modcal calibrate --known-base --known-marker: process wall best "
        f"{min(command.walls):.2f} s, its time_s {statistics.median(command.time_s):.3f} s"
    )


def startup() -> None:
    walls = startup_walls()
    print("\nstart-up (best of 15 process walls, taken in turn)")
    for name, wall in walls.items():
        print(f"  {name}: {wall:.3f} s")
    base = walls["import pinocchio, numpy"]
    print(
        f"  import modcal_pin / import pinocchio, numpy: {walls['import modcal_pin'] / base:.2f}; "
        f"from modcal_pin import identify / the same: "
        f"{walls['from modcal_pin import identify'] / base:.2f}"
    )
    print(
        f"  modcal --help / from modcal_pin import identify: "
        f"{walls['modcal --help'] / walls['from modcal_pin import identify']:.2f}; "
        f"modcal --help imports {', '.join(help_imports()) or 'none'} of numpy, pinocchio, "
        "scipy, meshcat"
    )


if __name__ == "__main__":
    quick = "--quick" in sys.argv
    poses_scaling([100, 1000, 10_000] if quick else [100, 1000, 3000, 10_000, 30_000, 100_000])
    modules_scaling([2, 4, 8, 16] if quick else [2, 4, 8, 16, 30])
    command_line(load_model("panda", ["panda_hand_tcp"]))
    startup()
