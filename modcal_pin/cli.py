"""The ``modcal`` command line: the only place that parses argv, prints and chooses exit codes.

Exit codes: 0 success, 1 a bad input or impossible request (one line on stderr), 2 a usage error
(argparse), 3 an internal error (a bug: run again with --verbose for the traceback).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
import traceback

import numpy as np

from .assembly_urdf import aim_to_urdf
from .errors import apply_errors, error_layout
from .exceptions import ModcalError
from .export import calibrated_origins, calibration_hash, export_urdf, overlay_yaml
from .files import refuse_overwriting_inputs, write_atomic
from .identify import IdentifyOptions, evaluate, identify
from .measurements import read_csv, write_csv
from .model import from_urdf_text, load_model
from .report import report_dict
from .simulate import random_configurations, random_errors, simulate_measurements

EPILOG_SIMULATE = """examples:
  modcal simulate ur10 --tool tool0 --poses 100 --seed 1 --truth-out truth.urdf -o data.csv
  modcal simulate robot.urdf --tool tcp --poses 50 --measure position --noise-mm 0.1 \\
      --validation-poses 100 --validation-out valid.csv --truth-out truth.urdf -o data.csv
"""
EPILOG_AIM2URDF = """examples:
  modcal aim2urdf examples/paper_scara.yaml -o scara.urdf
  modcal aim2urdf my_robot.yaml -o my_robot.urdf --catalog my_modules/
"""
EPILOG_EVALUATE = """examples:
  modcal evaluate calibrated.urdf valid.csv --tool tool0
  modcal evaluate ur10 valid.csv --tool tool0 --json
"""
EPILOG_CALIBRATE = """examples:
  modcal calibrate ur10 data.csv --tool tool0 -o calibrated.urdf --report report.json
  modcal calibrate robot.urdf data.csv --tool tcp --model 7 --validate valid.csv \\
      --noise-mm 0.05 --noise-mrad 0.1 -o calibrated.urdf --report report.json
"""


def _add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("robot", metavar="ROBOT",
                        help="URDF file, AIM assembly file (.yaml/.json), or an example-robot-data name "
                             "such as ur10, panda, tiago_no_hand")
    parser.add_argument("--catalog", metavar="DIR", help="module catalog folder for AIM files (default: the packaged one)")
    parser.add_argument("--tool", action="append", required=True, metavar="FRAME",
                        help="measured frame (repeat, or separate with commas, for several)")
    parser.add_argument("--package-dir", action="append", default=None, metavar="DIR",
                        help="folder to resolve package:// URIs in (repeatable)")


def _add_error_model_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--measure", choices=("pose", "position"), default=None,
                        help="full poses or positions only (default: pose; calibrate: what the data hold)")
    parser.add_argument("--base", action="store_true",
                        help="also model the registration of the robot base in the measurement frame")
    parser.add_argument("--no-tool-block", action="store_true",
                        help="do not model an error on the fixed joint carrying each measured frame")


def _add_noise_arguments(parser: argparse.ArgumentParser, role: str) -> None:
    parser.add_argument("--noise-mm", type=float, default=0.05, metavar="S",
                        help=f"position noise std per axis in mm ({role}; default 0.05)")
    parser.add_argument("--noise-mrad", type=float, default=0.1, metavar="S",
                        help=f"orientation noise std per axis in mrad ({role}; default 0.1)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="modcal",
        description="Kinematic calibration of modular and URDF robots (local POE, Chen & Yang 1997) on Pinocchio.",
        epilog="Run 'modcal COMMAND --help' for the options and examples of each command.")
    parser.add_argument("--verbose", action="store_true", help="log progress and show tracebacks of errors")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    aim = commands.add_parser("aim2urdf", help="compile an AIM assembly file into a URDF",
                              epilog=EPILOG_AIM2URDF, formatter_class=argparse.RawDescriptionHelpFormatter)
    aim.add_argument("aim", metavar="AIM.yaml", help="assembly incidence matrix (YAML or JSON, see README)")
    aim.add_argument("-o", "--output", required=True, metavar="URDF", help="URDF file to write")
    aim.add_argument("--catalog", metavar="DIR", help="module catalog folder (default: the packaged one)")

    sim = commands.add_parser("simulate", help="simulate measurements of a robot with random kinematic errors",
                              epilog=EPILOG_SIMULATE, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_robot_arguments(sim)
    sim.add_argument("--poses", type=int, required=True, metavar="N", help="number of configurations")
    sim.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    sim.add_argument("--error-mm", type=float, default=1.0, metavar="E",
                     help="std of the placement translation errors in mm (default 1)")
    sim.add_argument("--error-mrad", type=float, default=1.0, metavar="E",
                     help="std of the placement rotation errors in mrad (default 1)")
    sim.add_argument("--offset-mrad", type=float, default=1.0, metavar="E",
                     help="std of the joint offsets in mrad, prismatic offsets use --error-mm (default 1)")
    _add_noise_arguments(sim, "added to the measurements")
    _add_error_model_arguments(sim)
    sim.add_argument("--truth-out", metavar="URDF", help="write the true (perturbed) robot as URDF here")
    sim.add_argument("--validation-poses", type=int, default=0, metavar="M",
                     help="also simulate M held-out configurations (needs --validation-out)")
    sim.add_argument("--validation-out", metavar="CSV", help="file for the held-out measurements")
    sim.add_argument("-o", "--output", required=True, metavar="CSV", help="measurement file to write")

    cal = commands.add_parser("calibrate", help="identify the kinematic errors from measurements",
                              epilog=EPILOG_CALIBRATE, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_robot_arguments(cal)
    cal.add_argument("data", metavar="DATA.csv", help="measurements (CSV, see README)")
    cal.add_argument("--model", choices=("6", "7"), default="6",
                     help="6: a twist per joint placement; 7: plus a joint offset (default 6)")
    _add_error_model_arguments(cal)
    _add_noise_arguments(cal, "weights the residuals")
    cal.add_argument("--units", choices=("m", "mm"), default="m", help="length unit of the data files (default m)")
    cal.add_argument("--angle-units", choices=("rad", "deg"), default="rad",
                     help="unit of revolute joint columns in the data files (default rad)")
    cal.add_argument("--validate", metavar="VALID.csv", help="held-out measurements to score the result on")
    cal.add_argument("--max-iterations", type=int, default=50, metavar="N", help="iteration limit (default 50)")
    cal.add_argument("--loss", choices=("linear", "huber", "soft_l1"), default="linear",
                     help="robust loss against outliers (default linear least squares)")
    cal.add_argument("--damping", choices=("none", "lm"), default="none",
                     help="Levenberg-Marquardt damping of the steps (default none)")
    cal.add_argument("-o", "--output", metavar="URDF", help="calibrated URDF to write")
    cal.add_argument("--report", metavar="JSON", help="report to write (JSON)")
    cal.add_argument("--overlay", metavar="YAML", help="per-joint origin changes to write (YAML, UR style)")

    ev = commands.add_parser("evaluate", help="score a robot model on measurements (e.g. a calibrated URDF on "
                             "held-out data)", epilog=EPILOG_EVALUATE, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_robot_arguments(ev)
    ev.add_argument("data", metavar="DATA.csv", help="measurements (CSV, see README)")
    ev.add_argument("--measure", choices=("pose", "position"), default=None,
                    help="compare full poses or positions only (default: what the data hold)")
    ev.add_argument("--units", choices=("m", "mm"), default="m", help="length unit of the data file (default m)")
    ev.add_argument("--angle-units", choices=("rad", "deg"), default="rad",
                    help="unit of revolute joint columns in the data file (default rad)")
    ev.add_argument("--json", action="store_true", help="print the figures as JSON")
    return parser


class _Progress:
    """Prints iteration progress on stderr once a run has taken longer than a couple of seconds."""

    def __init__(self, what: str, after_s: float = 2.0):
        self.what, self.after_s, self.started = what, after_s, time.perf_counter()

    def __call__(self, iteration: int, cost: float, step: float) -> None:
        if time.perf_counter() - self.started > self.after_s:
            print(f"{self.what}: iteration {iteration}, cost {cost:.6g}, step {step:.3g}", file=sys.stderr, flush=True)


def _millimetres(value: float) -> str:
    return f"{value * 1e3:.4f} mm"


AIM_SUFFIXES = (".yaml", ".yml", ".json")


def _load_robot(args):
    """The robot named on the command line: URDF file, AIM assembly file or example-robot-data name."""
    frames = ",".join(args.tool)
    if str(args.robot).lower().endswith(AIM_SUFFIXES):
        compiled = aim_to_urdf(args.robot, args.catalog)
        return from_urdf_text(compiled.urdf, frames, args.package_dir, source=str(args.robot))
    return load_model(args.robot, frames, args.package_dir)


def run_aim2urdf(args) -> int:
    refuse_overwriting_inputs([args.output], [args.aim])
    compiled = aim_to_urdf(args.aim, args.catalog)
    write_atomic(args.output, compiled.urdf)
    print(f"{compiled.assembly.name}: {len(compiled.links)} modules, {len(compiled.movable_joints)} movable joints "
          f"({', '.join(compiled.movable_joints)}); end-effector frames: {', '.join(compiled.leaf_frames)}")
    print(f"wrote {args.output}")
    return 0


def run_simulate(args) -> int:
    refuse_overwriting_inputs([args.output, args.truth_out, args.validation_out], [args.robot])
    if args.validation_poses and not args.validation_out:
        raise ModcalError("--validation-poses needs --validation-out FILE")
    model = _load_robot(args)
    measure = args.measure or "pose"
    rng = np.random.default_rng(args.seed)
    layout = error_layout(model, offsets=args.offset_mrad > 0, tool=not args.no_tool_block, base=args.base)
    errors = random_errors(layout, rng, args.error_mm * 1e-3, args.error_mrad * 1e-3, args.offset_mrad * 1e-3)
    truth = apply_errors(model, errors)
    values = random_configurations(model, args.poses, rng)
    data = simulate_measurements(truth, values, rng, measure, args.noise_mm * 1e-3, args.noise_mrad * 1e-3)
    outputs = {args.output: data}
    if args.validation_poses:
        held_out = random_configurations(model, args.validation_poses, rng)
        outputs[args.validation_out] = simulate_measurements(truth, held_out, rng, measure, args.noise_mm * 1e-3,
                                                             args.noise_mrad * 1e-3)
    truth_text = export_urdf(model, truth, layout) if args.truth_out else None
    for path, measurements in outputs.items():
        write_csv(path, measurements)
    if truth_text is not None:
        write_atomic(args.truth_out, truth_text)
    stats = evaluate(model, data, measure)
    print(f"simulated {len(data)} {measure} measurements of {', '.join(model.frames)} on {model.name} "
          f"({layout.size} error parameters); nominal model RMS error {_millimetres(stats.rms_position_m)}")
    print("wrote " + ", ".join(str(p) for p in [*outputs, args.truth_out] if p))
    return 0


def run_calibrate(args) -> int:
    refuse_overwriting_inputs([args.output, args.report, args.overlay], [args.robot, args.data, args.validate])
    model = _load_robot(args)
    prismatic = [j for j, kind in zip(model.joints, model.joint_kinds) if kind == "prismatic"]
    data = read_csv(args.data, length_unit=args.units, angle_unit=args.angle_units, prismatic_joints=prismatic)
    measure = args.measure or data.measure
    layout = error_layout(model, offsets=args.model == "7", tool=not args.no_tool_block, base=args.base)
    options = IdentifyOptions(noise_m=args.noise_mm * 1e-3, noise_rad=args.noise_mrad * 1e-3,
                              max_iterations=args.max_iterations, loss=args.loss, damping=args.damping)
    logging.getLogger(__name__).info("identifying %d parameters from %d measurements", layout.size, len(data))
    result = identify(model, data, layout, options, measure=measure, progress=_Progress("identification"))
    validation = None
    if args.validate:
        held_out = read_csv(args.validate, length_unit=args.units, angle_unit=args.angle_units,
                            prismatic_joints=prismatic)
        validation = (evaluate(model, held_out, measure), evaluate(result.calibrated, held_out, measure))
    urdf_text = export_urdf(model, result.calibrated, layout) if args.output else None
    overlay = overlay_yaml(model, result.calibrated, layout) if args.overlay else None
    digest = calibration_hash(calibrated_origins(model, result.calibrated, layout)) if model.source_urdf else None
    report = report_dict(result, validation, {"calibration_hash": digest})
    for path, text in ((args.output, urdf_text), (args.overlay, overlay),
                       (args.report, json.dumps(report, indent=2) + "\n")):
        if path:
            write_atomic(path, text)
    print(f"{model.name}: {result.n_identifiable} of {result.n_parameters} parameters identifiable, "
          f"{result.iterations} iterations, {'converged' if result.converged else 'NOT converged'} "
          f"({result.stop_reason}), {result.time_s:.3f} s")
    print(f"calibration RMS position error {_millimetres(result.before.rms_position_m)} -> "
          f"{_millimetres(result.after.rms_position_m)}")
    if validation is not None:
        print(f"validation RMS position error {_millimetres(validation[0].rms_position_m)} -> "
              f"{_millimetres(validation[1].rms_position_m)}")
    written = [p for p in (args.output, args.overlay, args.report) if p]
    if written:
        print("wrote " + ", ".join(written))
    return 0


def run_evaluate(args) -> int:
    model = _load_robot(args)
    prismatic = [j for j, kind in zip(model.joints, model.joint_kinds) if kind == "prismatic"]
    data = read_csv(args.data, length_unit=args.units, angle_unit=args.angle_units, prismatic_joints=prismatic)
    stats = evaluate(model, data, args.measure)
    if args.json:
        print(json.dumps(stats.as_dict()))
        return 0
    line = (f"{model.name} on {len(data)} measurements: RMS position error {_millimetres(stats.rms_position_m)}, "
            f"max {_millimetres(stats.max_position_m)}")
    if stats.rms_orientation_rad is not None:
        line += f"; RMS orientation error {stats.rms_orientation_rad * 1e3:.4f} mrad"
    print(line)
    return 0


COMMANDS = {"aim2urdf": run_aim2urdf, "simulate": run_simulate, "calibrate": run_calibrate, "evaluate": run_evaluate}


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:   # --help (0) or a usage error (2), already printed by argparse
        return int(done.code or 0)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        return COMMANDS[args.command](args)
    except ModcalError as err:
        if args.verbose:
            traceback.print_exc()
        print(f"modcal: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("modcal: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # a bug, not bad input
        if args.verbose:
            traceback.print_exc()
        print(f"modcal: internal error: {type(err).__name__}: {err} (run with --verbose for the traceback)",
              file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
