"""modcal_pin against FIGAROH 1.0.2 on the same data: held-out accuracy and identification time.

    .venv/bin/pip install -e '.[bench]'
    .venv/bin/python benchmarks/bench_vs_figaroh.py [--out DIR] [--repeats 7] [--skip-figaroh-talos]

Prints three tables (1 to 1.5 minutes, most of it FIGAROH's TALOS solve):

1. Simulated UR10 (example-robot-data): 100 calibration + 100 held-out full poses of tool0 in the
   root frame, from a true robot with 1 mm / 1 mrad placement errors (tool mount included) and
   1 mrad joint offsets; noise 0.05 mm / 0.1 mrad per axis; seed 0. The data are written once with
   ``modcal_pin.write_csv`` to ``DIR/ur10_calibration.csv`` and ``DIR/ur10_held_out.csv``; FIGAROH
   reads ``DIR/figaroh_ur10_*.csv``, the same rows with its column names (``x1, y1, z1, phix1,
   phiy1, phiz1``: positions copied as text, quaternions turned into roll/pitch/yaw); the script
   checks that modcal_pin reads the same numbers from both.
2. Real TALOS left arm (examples/data/talos, 61 positions): the first 20 of
   ``default_rng(0).permutation(61)`` are held out, the other 41 calibrate; device frame and marker
   estimated by both tools.
3. The UR10 modcal_pin timing again while another process keeps one core busy (a numpy matmul loop
   on one BLAS thread, ended after at most 60 s and killed when the timing is done).

Every table prints its floor, measured in the same run: one pass of Pinocchio forward
   kinematics, frame placement and frame Jacobian over the calibration configurations, times the
   iterations modcal_pin used.

modcal_pin: ``identify`` with the noise as weights; its time is ``result.convergence.time_s``,
median of ``--repeats`` runs, its own BLAS settings (table 3 adds one BLAS thread). FIGAROH: a
``BaseCalibration`` subclass whose cost is FIGAROH's SE(3) log-map residual weighted by its
``apply_measurement_weighting`` (1 / noise), built from a unified YAML config written to DIR;
``initialize()`` (data and parameter selection, ``full_params``), then
``solve_optimisation(method="lm")`` (scipy's MINPACK LM with a finite-difference Jacobian, FIGAROH's
default solver). Its times: set-up = config parse + ``initialize()``; LM = the ``least_squares``
calls inside ``solve_optimisation``; one BLAS thread (threadpoolctl), its fastest setting. Held-out
figures come from FIGAROH's ``calc_updated_fkm`` with its fitted parameters on the held-out
configurations (read with its ``PoseObservations``). DIR defaults to benchmarks/out/ (a
``.gitignore`` there keeps it out of git).
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")  # FIGAROH imports matplotlib.pyplot

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import yaml  # noqa: E402
from fresh_process import calibrate_command, fresh_and_warm  # noqa: E402

from modcal_pin import (  # noqa: E402
    IdentifyOptions,
    Problem,
    apply_errors,
    error_layout,
    evaluate,
    identify,
    load_model,
    random_configurations,
    random_errors,
    read_csv,
    simulate_measurements,
    write_csv,
)

ROOT = Path(__file__).resolve().parent.parent
TALOS_DIR = ROOT / "examples" / "data" / "talos"
TALOS_URDF = TALOS_DIR / "talos_full_v2.urdf"
TALOS_CSV = TALOS_DIR / "talos_left_arm_02_10_contact.csv"
TALOS_FRAME = "gripper_left_base_link"
UR10_NOISE = dict(noise_m=5e-5, noise_rad=1e-4)
TALOS_NOISE_M = 1e-3
LOAD_SECONDS = 60

try:
    with warnings.catch_warnings():
        # FIGAROH imports ndcurves, which registers a converter Pinocchio already registered
        warnings.filterwarnings("ignore", message=".*to-Python converter.*")
        import figaroh
        import figaroh.calibration.base_calibration as figaroh_base
        from figaroh.calibration.base_calibration import BaseCalibration
        from figaroh.calibration.calibration_tools import calc_updated_fkm
        from figaroh.data.observations import PoseObservations
        from pinocchio.robot_wrapper import RobotWrapper
        from threadpoolctl import threadpool_info, threadpool_limits
    FIGAROH_VERSION = getattr(figaroh, "__version__", None)
    FIGAROH_MISSING = None
except ImportError as err:  # the table still prints modcal_pin and the floor
    FIGAROH_MISSING = f"figaroh not importable ({err}); pip install -e '.[bench]'"
    FIGAROH_VERSION = None


# -- floor -----------------------------------------------------------------------------------------
def fk_jacobian_pass_s(model, data, repeats: int = 21) -> float:
    """Median time of one pass of forwardKinematics + updateFramePlacement + computeFrameJacobian
    over the configurations of ``data`` (the measured frame of ``model``)."""
    pm = model.pinocchio_model()
    pdata = pm.createData()
    fid = pm.getFrameId(model.frames[0], pin.BODY)
    if fid >= pm.nframes:
        fid = pm.getFrameId(model.frames[0])
    Q = model.configurations(data.values_for(model.joints, model.joint_kinds))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for q in Q:
            pin.forwardKinematics(pm, pdata, q)
            pin.updateFramePlacement(pm, pdata, fid)
            pin.computeFrameJacobian(pm, pdata, q, fid)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


# -- modcal_pin ------------------------------------------------------------------------------------
def run_modcal(model, fit, held_out, layout, options, repeats, **known):
    """identify() ``repeats`` times: the last result, the median time_s, the held-out RMS [m]."""
    results = [identify(Problem(model, fit, layout, **known), options) for _ in range(repeats)]
    result = results[-1]
    registration = (
        None
        if known.get("known_base") and known.get("known_marker")
        else result.registration.fitted
    )
    rms = evaluate(result.fit.calibrated, held_out, registration=registration).rms_position_m
    return result, statistics.median(r.convergence.time_s for r in results), rms


# -- FIGAROH ---------------------------------------------------------------------------------------
if FIGAROH_MISSING is None:

    class WeightedCalibration(BaseCalibration):
        """FIGAROH's calibration with its SE(3) log-map residuals weighted by 1 / measurement_std
        (``apply_measurement_weighting``), as in its robot examples."""

        evaluations = 0

        def cost_function(self, var):
            self.evaluations += 1
            estimated = calc_updated_fkm(
                self.model, self.data, var, self.q_measured, self.calib_config
            )
            return self.apply_measurement_weighting(
                self._compute_logmap_residuals(self.PEE_measured, estimated)
            )


def figaroh_config(
    path: Path, name, tool_frame, reference_joint, measurable, data_file, n_samples
) -> Path:
    """A FIGAROH unified config (the only format 1.0 reads) for a full_params calibration."""
    config = {
        "robot": {"name": name},
        "tasks": {
            "calibration": {
                "enabled": True,
                "type": "kinematic_calibration",
                "parameters": {"calibration_level": "full_params", "include_non_geometric": False},
                "kinematics": {
                    "base_frame": "universe",
                    "tool_frame": tool_frame,
                    "free_flying_base": False,
                },
                "measurements": {
                    "markers": [
                        {"reference_joint": reference_joint, "measurable_dof": list(measurable)}
                    ],
                    "poses": {"base_pose": None, "tool_pose": None},
                },
                "data": {"source_file": str(data_file), "number_of_samples": n_samples},
            }
        },
    }
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


class _TimedLeastSquares:
    """Stands in for scipy's least_squares inside FIGAROH's solver and adds up its time."""

    def __init__(self, function):
        self.function, self.seconds, self.nfev, self.calls = function, 0.0, 0, 0

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        out = self.function(*args, **kwargs)
        self.seconds += time.perf_counter() - t0
        self.nfev += int(out.nfev)
        self.calls += 1
        return out


def run_figaroh(urdf, config, known_baseframe, std, held_out_csv, held_out_del=(), del_list=()):
    """One FIGAROH calibration: dict of set-up and LM times, parameters, held-out RMS [m]."""
    robot = RobotWrapper(
        pin.buildModelFromUrdf(str(urdf))
    )  # kinematics only: the URDFs' meshes are not needed
    original = figaroh_base.least_squares
    timed = _TimedLeastSquares(original)
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        calib = WeightedCalibration(robot, str(config), del_list=list(del_list))
        calib.calib_config["known_baseframe"] = known_baseframe  # not read from the YAML by FIGAROH
        calib.calib_config["known_tipframe"] = False  # the tool mount / marker is estimated
        calib.calib_config["measurement_std"] = std
        calib.initialize()
        t1 = time.perf_counter()
        figaroh_base.least_squares = timed
        try:
            result, outliers = calib.solve_optimisation(method="lm")
        finally:
            figaroh_base.least_squares = original
        t2 = time.perf_counter()
        cfg = calib.calib_config
        observations = PoseObservations.from_csv(
            str(held_out_csv), calib.model, cfg, del_list=list(held_out_del)
        )
        measured, q = observations.to_legacy(calib.model, cfg)
        n = len(q)
        predicted = calc_updated_fkm(calib.model, calib.data, result.x, q, dict(cfg, NbSample=n))
    rows = cfg["calibration_index"]
    dp = predicted.reshape(rows, n)[:3] - measured.reshape(rows, n)[:3]
    return {
        "setup_s": t1 - t0,
        "lm_s": timed.seconds,
        "solve_s": t2 - t1,
        "nfev": timed.nfev,
        "fits": timed.calls,
        "cost_evaluations": calib.evaluations,
        "n_params": len(cfg["param_name"]),
        "outliers": list(outliers),
        "success": bool(result.success),
        "held_out_m": float(np.sqrt(np.mean(np.sum(dp**2, axis=0)))),
    }


def repeat_figaroh(repeats, *args, **kwargs):
    """Median set-up and LM times over ``repeats`` runs (the figures of the last run otherwise)."""
    runs = [run_figaroh(*args, **kwargs) for _ in range(repeats)]
    out = dict(runs[-1])
    for key in ("setup_s", "lm_s", "solve_s"):
        out[key] = statistics.median(r[key] for r in runs)
    out["runs"] = repeats
    return out


def figaroh_or_reason(function, *args, **kwargs):
    if FIGAROH_MISSING is not None:
        return FIGAROH_MISSING
    try:
        return function(*args, **kwargs)
    except Exception as err:  # a FIGAROH failure is a row of the table, not the end of the run
        return f"{type(err).__name__}: {err}"


# -- data ------------------------------------------------------------------------------------------
def figaroh_copy(src: Path, dst: Path) -> None:
    """The modcal_pin CSV ``src`` in FIGAROH's columns: x1, y1, z1 copied as text, the quaternion as
    phix1, phiy1, phiz1 (roll, pitch, yaw; R = Rz Ry Rx, Pinocchio's rpy, FIGAROH's convention)."""
    with open(src, newline="") as handle:
        rows = list(csv.DictReader(handle))
    pose = ("x", "y", "z", "qx", "qy", "qz", "qw")
    joints = [c for c in rows[0] if c not in pose]
    with open(dst, "w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(joints + ["x1", "y1", "z1", "phix1", "phiy1", "phiz1"])
        for r in rows:
            quaternion = pin.Quaternion(
                *(float(r[k]) for k in ("qw", "qx", "qy", "qz"))
            ).normalized()
            rpy = pin.rpy.matrixToRpy(quaternion.toRotationMatrix())
            writer.writerow(
                [r[j] for j in joints] + [r["x"], r["y"], r["z"]] + [repr(float(a)) for a in rpy]
            )


def same_numbers(a, b) -> tuple[float, float]:
    """Largest position [m] and rotation-matrix differences between two readings of the same
    rows."""
    dp = float(np.max(np.abs(a.positions - b.positions)))
    dr = float(np.max(np.abs(a.rotations - b.rotations))) if a.rotations is not None else 0.0
    assert a.joint_names == b.joint_names and np.array_equal(a.joint_values, b.joint_values)
    return dp, dr


def ur10_data(out: Path):
    rng = np.random.default_rng(0)
    model = load_model("ur10", ["tool0"])
    truth_layout = error_layout(model, offsets=True)
    truth = apply_errors(model, random_errors(truth_layout, rng, 1e-3, 1e-3, 1e-3))
    files = {}
    for name in ("calibration", "held_out"):
        data = simulate_measurements(
            truth, random_configurations(model, 100, rng), rng, **UR10_NOISE
        )
        files[name] = out / f"ur10_{name}.csv"
        write_csv(files[name], data)
        files["figaroh_" + name] = out / f"figaroh_ur10_{name}.csv"
        figaroh_copy(files[name], files["figaroh_" + name])
    fit, held_out = read_csv(files["calibration"]), read_csv(files["held_out"])
    check = max(
        same_numbers(read_csv(files[f"figaroh_{n}"]), d)
        for n, d in (("calibration", fit), ("held_out", held_out))
    )
    return model, truth, fit, held_out, files, check


# -- load ------------------------------------------------------------------------------------------
BUSY_LOOP = f"""
import os, sys, time, numpy as np
# the script pinned to some cores (taskset): load one of the others
if hasattr(os, "sched_setaffinity"):
    others = set(range(os.cpu_count() or 1)) - os.sched_getaffinity(0)
    if others:
        os.sched_setaffinity(0, {{min(others)}})
a = np.random.default_rng(0).random((300, 300))
print("ready", flush=True)
end = time.time() + {LOAD_SECONDS}
while time.time() < end:
    a = a @ a
    a /= np.abs(a).max()
"""


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a process (Linux /proc), None elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def under_load(function):
    """(function(), share of one core the child used meanwhile or None) while a child process keeps
    one core busy; the child is always killed."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    child = subprocess.Popen(
        [sys.executable, "-c", BUSY_LOOP], stdout=subprocess.PIPE, env=env, text=True
    )
    try:
        child.stdout.readline()  # "ready": numpy imported, the loop starts
        time.sleep(0.3)
        cpu0, t0 = _cpu_seconds(child.pid), time.perf_counter()
        value = function()
        cpu1, t1 = _cpu_seconds(child.pid), time.perf_counter()
        busy = (
            None
            if cpu0 is None or cpu1 is None or child.poll() is not None
            else (cpu1 - cpu0) / (t1 - t0)
        )
        return value, busy
    finally:
        child.kill()
        child.wait()


# -- printing --------------------------------------------------------------------------------------
def table(title, header, rows, notes=()):
    widths = [max(len(str(x)) for x in column) for column in zip(header, *rows)]
    line = "  ".join(f"{{:<{w}}}" for w in widths)
    print(f"\n{title}")
    print(line.format(*header))
    print("  ".join("-" * w for w in widths))
    for row in rows:
        print(line.format(*(str(x) for x in row)))
    for note in notes:
        print(note)
    sys.stdout.flush()


def mm(x):
    return f"{x * 1e3:.4f}"


def sec(x):
    return f"{x:.4f}" if x < 10 else f"{x:.2f}"


def figaroh_row(label, f, floor_s):
    if isinstance(f, str):
        return [label, "-", f"not run: {f}", "-", "-", "-"]
    total = f["setup_s"] + f["lm_s"]
    runs = f"median of {f['runs']}" if f.get("runs", 1) > 1 else "1 run"
    status = "" if f["success"] else ", LM did not converge"
    outliers = f", {len(f['outliers'])} outlier(s) dropped" if f["outliers"] else ""
    return [
        label,
        f["n_params"],
        mm(f["held_out_m"]),
        f"LM {sec(f['lm_s'])} + set-up {sec(f['setup_s'])} = {sec(total)} ({runs})",
        f"{f['cost_evaluations']} cost evals (LM nfev {f['nfev']}), "
        f"{f['fits']} fit(s){status}{outliers}",
        f"{total / floor_s:.0f}",
    ]


def modcal_row(label, result, t, rms, floor_pass_s):
    floor_s = floor_pass_s * result.convergence.iterations
    return [
        label,
        f"{result.statistics.n_identifiable} of {result.fit.n_parameters}",
        mm(rms),
        sec(t),
        f"{result.convergence.iterations} iterations",
        f"{t / floor_s:.1f}",
    ]


HEADER = ["", "parameters", "held-out RMS [mm]", "identification time [s]", "work", "time / floor"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=ROOT / "benchmarks" / "out",
        help="folder for the data and FIGAROH configs (default: benchmarks/out)",
    )
    parser.add_argument(
        "--repeats", type=int, default=7, help="modcal_pin runs per timing (median)"
    )
    parser.add_argument(
        "--figaroh-repeats", type=int, default=3, help="FIGAROH UR10 runs per timing (median)"
    )
    parser.add_argument(
        "--skip-figaroh-talos", action="store_true", help="skip FIGAROH's ~1 min TALOS solve"
    )
    args = parser.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    gitignore = out / ".gitignore"
    if not gitignore.exists():
        gitignore.write_text("# written by benchmarks/bench_vs_figaroh.py\n*\n")
    started = time.perf_counter()
    blas = (
        ", ".join(f"{i['internal_api']} {i['num_threads']} threads" for i in threadpool_info())
        if FIGAROH_MISSING is None
        else "threadpoolctl not installed"
    )
    print(
        f"modcal_pin vs FIGAROH {FIGAROH_VERSION or '(not installed)'}; {os.cpu_count()} CPUs; "
        f"BLAS: {blas}; data and configs in {out}"
    )

    # 1. UR10 -------------------------------------------------------------------------------------
    model, truth, fit, held_out, files, (dp, dr) = ur10_data(out)
    floor_pass = fk_jacobian_pass_s(model, fit)
    options = IdentifyOptions(**UR10_NOISE)
    known = run_modcal(
        model,
        fit,
        held_out,
        error_layout(model),
        options,
        args.repeats,
        known_base=True,
        known_marker=True,
    )
    unknown = run_modcal(
        model, fit, held_out, error_layout(model, tool=False), options, args.repeats
    )
    std = {"position": UR10_NOISE["noise_m"], "orientation": UR10_NOISE["noise_rad"]}
    fig_known = figaroh_or_reason(
        repeat_figaroh,
        args.figaroh_repeats,
        model.source,
        figaroh_config(
            out / "figaroh_ur10_known_base.yaml",
            "ur10",
            "tool0",
            "wrist_3_joint",
            [True] * 6,
            files["figaroh_calibration"],
            len(fit),
        ),
        True,
        std,
        files["figaroh_held_out"],
    )
    fig_unknown = figaroh_or_reason(
        repeat_figaroh,
        args.figaroh_repeats,
        model.source,
        figaroh_config(
            out / "figaroh_ur10_unknown_base.yaml",
            "ur10",
            "tool0",
            "wrist_3_joint",
            [True] * 6,
            files["figaroh_calibration"],
            len(fit),
        ),
        False,
        std,
        files["figaroh_held_out"],
    )
    result, t_known, rms_known = known
    floor_s = floor_pass * result.convergence.iterations
    # what a command-line user gets: the first identify() of a fresh process, and the whole command
    case = {"robot": "ur10", "tool": "tool0", "csv": files["calibration"], "known": True}
    runs = fresh_and_warm(case | UR10_NOISE)
    fresh = statistics.median(runs.fresh)
    command = calibrate_command(case | UR10_NOISE)
    ratio = (
        f"{(fig_known['setup_s'] + fig_known['lm_s']) / t_known:.0f}x warm, "
        f"{(fig_known['setup_s'] + fig_known['lm_s']) / fresh:.0f}x fresh process"
        if isinstance(fig_known, dict)
        else "n/a (FIGAROH not run)"
    )
    table(
        f"1. UR10 simulated: {len(fit)} calibration + {len(held_out)} held-out full poses of "
        "tool0, 1 mm / 1 mrad placement errors, 1 mrad joint offsets, "
        "noise 0.05 mm / 0.1 mrad, seed 0",
        HEADER,
        [
            [
                "noise floor (true robot)",
                "-",
                mm(evaluate(truth, held_out).rms_position_m),
                "-",
                "-",
                "-",
            ],
            modcal_row("modcal_pin, known base & marker", *known, floor_pass),
            modcal_row(
                "  the same, first call of a fresh process", result, fresh, rms_known, floor_pass
            ),
            modcal_row("modcal_pin, device frame & marker estimated", *unknown, floor_pass),
            figaroh_row("FIGAROH LM, known base, tool frame estimated", fig_known, floor_s),
            figaroh_row("FIGAROH LM, base & tool frame estimated", fig_unknown, floor_s),
        ],
        [
            f"floor: FK + frame placement + frame Jacobian over {len(fit)} configurations = "
            f"{floor_pass * 1e3:.3f} ms/pass x {result.convergence.iterations} modcal_pin "
            f"iterations = {floor_s * 1e3:.2f} ms (each row's time / floor uses its own modcal_pin "
            "iterations; FIGAROH rows the known-base row's)",
            f"(FIGAROH LM + set-up) / modcal_pin, known base: {ratio}",
            f"fresh process: time_s of the first identify() in each of {len(runs.fresh)} "
            f"interpreters {', '.join(f'{t * 1e3:.1f}' for t in runs.fresh)} ms, "
            f"{runs.ratio:.2f}x the later calls of the same process; modcal calibrate "
            f"--known-base --known-marker: process wall best {min(command.walls):.3f} s, "
            f"median {statistics.median(command.walls):.3f} s of {len(command.walls)}",
            f"data: {files['calibration'].name}, {files['held_out'].name} (modcal_pin.write_csv); "
            f"FIGAROH reads {files['figaroh_calibration'].name}, {files['figaroh_held_out'].name}: "
            f"same rows, largest difference as read by modcal_pin {dp:.1e} m, "
            f"{dr:.1e} (rotation matrix entries)",
            "FIGAROH on 1 BLAS thread (threadpoolctl), its fastest setting; modcal_pin with its "
            "own BLAS settings (no limit set by this script)",
        ],
    )

    # 2. TALOS ------------------------------------------------------------------------------------
    talos = load_model(str(TALOS_URDF), [TALOS_FRAME])
    everything = read_csv(TALOS_CSV)
    order = np.random.default_rng(0).permutation(len(everything))
    held_rows, fit_rows = np.sort(order[:20]), np.sort(order[20:])
    t_fit, t_held = everything.subset(fit_rows), everything.subset(held_rows)
    t_floor_pass = fk_jacobian_pass_s(talos, t_fit)
    t_modcal = run_modcal(
        talos,
        t_fit,
        t_held,
        error_layout(talos, tool=False),
        IdentifyOptions(noise_m=TALOS_NOISE_M),
        args.repeats,
    )
    t_result, t_time, _ = t_modcal
    t_floor_s = t_floor_pass * t_result.convergence.iterations
    if args.skip_figaroh_talos:
        t_fig = "--skip-figaroh-talos"
    else:
        t_fig = figaroh_or_reason(
            run_figaroh,
            TALOS_URDF,
            figaroh_config(
                out / "figaroh_talos.yaml",
                "talos",
                TALOS_FRAME,
                "arm_left_7_joint",
                [True] * 3 + [False] * 3,
                TALOS_CSV,
                len(everything),
            ),
            False,
            {"position": TALOS_NOISE_M, "orientation": 1e-2},
            TALOS_CSV,
            held_out_del=[int(i) for i in fit_rows],
            del_list=[int(i) for i in held_rows],
        )
    t_ratio = (
        f"{(t_fig['setup_s'] + t_fig['lm_s']) / t_time:.0f}x"
        if isinstance(t_fig, dict)
        else "n/a (FIGAROH not run)"
    )
    table(
        f"2. TALOS real ({TALOS_CSV.name}, {TALOS_FRAME}, positions): {len(t_fit)} calibration "
        f"rows, {len(t_held)} held out (first 20 of default_rng(0).permutation({len(everything)}))",
        HEADER,
        [
            ["noise floor", "-", "n/a (real data)", "-", "-", "-"],
            modcal_row("modcal_pin, device frame & marker estimated", *t_modcal, t_floor_pass),
            figaroh_row("FIGAROH LM, base & tool frame estimated", t_fig, t_floor_s),
        ],
        [
            f"floor: FK + frame placement + frame Jacobian over {len(t_fit)} configurations = "
            f"{t_floor_pass * 1e3:.3f} ms/pass x {t_result.convergence.iterations} modcal_pin "
            f"iterations = {t_floor_s * 1e3:.2f} ms",
            f"(FIGAROH LM + set-up) / modcal_pin: {t_ratio}",
            "FIGAROH reads the original CSV; its del_list masks the 20 held-out rows (and the 41 "
            "fit rows for the held-out check)",
        ],
    )

    # 3. UR10 under load --------------------------------------------------------------------------
    def modcal_ur10(threads=None):
        if (
            threads is None or FIGAROH_MISSING is not None
        ):  # threadpoolctl comes with the bench extra
            return run_modcal(
                model,
                fit,
                held_out,
                error_layout(model),
                options,
                args.repeats,
                known_base=True,
                known_marker=True,
            )
        with threadpool_limits(limits=threads):
            return run_modcal(
                model,
                fit,
                held_out,
                error_layout(model),
                options,
                args.repeats,
                known_base=True,
                known_marker=True,
            )

    def loaded():
        return (
            fk_jacobian_pass_s(model, fit),
            modcal_ur10(),
            None if FIGAROH_MISSING else modcal_ur10(1),
        )

    idle_one = None if FIGAROH_MISSING else modcal_ur10(1)
    (l_floor_pass, l_known, l_one), busy = under_load(loaded)
    l_result, l_time, _ = l_known
    l_floor_s = l_floor_pass * l_result.convergence.iterations
    l_ratio = (
        f"{(fig_known['setup_s'] + fig_known['lm_s']) / l_time:.0f}x"
        if isinstance(fig_known, dict)
        else "n/a (FIGAROH not run)"
    )
    rows = [
        modcal_row("modcal_pin, idle", *known, floor_pass),
        modcal_row("modcal_pin, under load", *l_known, l_floor_pass),
    ]
    if idle_one is not None:
        rows += [
            modcal_row("modcal_pin, 1 BLAS thread, idle", *idle_one, floor_pass),
            modcal_row("modcal_pin, 1 BLAS thread, under load", *l_one, l_floor_pass),
        ]
    table(
        "3. UR10 as in 1 (known base & marker), modcal_pin while another process keeps one core "
        "busy (numpy matmul loop, 1 BLAS thread)",
        HEADER,
        rows,
        [
            f"floor under load: {l_floor_pass * 1e3:.3f} ms/pass x "
            f"{l_result.convergence.iterations} iterations = {l_floor_s * 1e3:.2f} ms (idle: "
            f"{floor_s * 1e3:.2f} ms)",
            "load process: "
            + (
                f"{busy:.0%} of a core during the loaded timings"
                if busy is not None
                else "CPU share not measured (no /proc)"
            ),
            f"(FIGAROH LM + set-up, idle, from table 1) / modcal_pin under load: {l_ratio}",
        ],
    )
    print(f"\ntotal run time {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
