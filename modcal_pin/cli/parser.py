"""The ``modcal`` command-line grammar: subcommands, flags, help texts and examples (no actions
here; view, planning and kit commands in their own ``*_grammar`` modules)."""

from __future__ import annotations

import argparse

from ..kit import DEFAULT_ACCURACY_M
from .arguments import (
    add_base_argument,
    add_compliance_arguments,
    add_contact_simulation_arguments,
    add_data_unit_arguments,
    add_error_model_arguments,
    add_lock_argument,
    add_noise_arguments,
    add_payload_arguments,
    add_random_error_arguments,
    add_registration_arguments,
    add_robot_arguments,
    add_simulated_compliance_arguments,
    seed,
)
from .fit_options import add_fit_arguments, add_tolerance_arguments
from .kit_grammar import add_kit_commands
from .planning_grammar import add_score_poses_command, add_select_poses_command
from .ros_grammar import add_export_command, add_ros_output_arguments
from .view_grammar import add_report_command, add_view_command

EPILOG_SIMULATE = """examples:
  modcal simulate ur10 --tool tool0 --poses 100 --seed 1 --truth-out truth.urdf -o data.csv
  modcal simulate robot.urdf --tool tcp --poses 50 --measure position --noise-mm 0.1 \\
      --validation-poses 100 --validation-out valid.csv --truth-out truth.urdf -o data.csv
"""
EPILOG_AIM2URDF = """examples:
  modcal aim2urdf examples/paper_scara.yaml -o scara.urdf
  modcal aim2urdf my_robot.yaml -o my_robot.urdf --catalog my_modules/
"""
EPILOG_DEMO = """examples:
  modcal demo                 # writes into ./modcal_demo
  modcal demo --out /tmp/demo --no-png   # no PNG (it needs Chromium: apt-get install chromium)
"""
EPILOG_FRAMES = """examples:
  modcal frames ur10                      # which name to give --tool
  modcal frames examples/paper_figure5.yaml
"""
EPILOG_EVALUATE = """examples:
  modcal evaluate truth.urdf valid.csv --tool tool0          # data in the robot's root frame
  modcal evaluate calibrated.urdf valid.csv --tool tool0 --registration report.json --json
  modcal evaluate robot.urdf tracker.csv --tool tool0 --fit-registration   # unknown device frame
"""
EPILOG_CALIBRATE = """examples:
  modcal calibrate robot.urdf tracker.csv --tool tool0 --measure position -o calibrated.urdf \\
      --report report.json
  modcal calibrate ur10 data.csv --tool tool0 --known-base --known-marker \\
      -o calibrated.urdf   # simulated data
  modcal calibrate robot.urdf mocap.csv --tool hand --columns mocap_map.yaml --loss cauchy \\
      --validate valid.csv --noise-mm 0.5 -o calibrated.urdf --report report.json

By default the device frame (T_device_base) and each marker's offset are estimated and kept out of
the robot: the calibrated URDF is the robot in its own base frame, the registration goes into the
report (and the overlay).
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="modcal",
        description="Kinematic calibration of modular and URDF robots (local POE, Chen & Yang "
        "1997) on Pinocchio.",
        epilog="Run 'modcal COMMAND --help' for the options and examples of each command.",
    )
    parser.add_argument(
        "--verbose", action="store_true", help="log progress and show tracebacks of errors"
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_aim2urdf_command(commands)
    _add_simulate_command(commands)
    _add_calibrate_command(commands)
    _add_cross_validate_command(commands)
    add_view_command(commands)
    add_report_command(commands)
    _add_demo_command(commands)
    _add_evaluate_command(commands)
    add_select_poses_command(commands)
    add_score_poses_command(commands)
    _add_frames_command(commands)
    add_kit_commands(commands)
    add_export_command(commands)
    return parser


def _add_aim2urdf_command(commands: argparse._SubParsersAction) -> None:
    aim = commands.add_parser(
        "aim2urdf",
        help="compile an AIM assembly file into a URDF",
        epilog=EPILOG_AIM2URDF,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    aim.add_argument(
        "aim", metavar="AIM.yaml", help="assembly incidence matrix (YAML or JSON, see README)"
    )
    aim.add_argument("-o", "--output", required=True, metavar="URDF", help="URDF file to write")
    aim.add_argument(
        "--catalog",
        metavar="DIR",
        help="module catalog: a folder of templates, or a Timor module set (modules.json, or "
        "a folder holding one); default: the packaged templates",
    )
    aim.add_argument(
        "--kit",
        metavar="KIT.yaml",
        help="apply the instance errors of a kit calibration (modules and connectors by serial); "
        "warns when the kit cannot predict this assembly",
    )
    aim.add_argument(
        "--accuracy-mm",
        type=float,
        default=DEFAULT_ACCURACY_M * 1e3,
        metavar="A",
        help="with --kit: the accuracy the assembly must be predicted to; a warning names the "
        "predicted std and where it comes from when it is beyond A (default %(default)g mm)",
    )
    add_tolerance_arguments(aim)


def _add_simulate_command(commands: argparse._SubParsersAction) -> None:
    sim = commands.add_parser(
        "simulate",
        help="simulate measurements of a robot with random kinematic errors",
        epilog=EPILOG_SIMULATE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_robot_arguments(sim)
    add_base_argument(sim)
    poses = sim.add_mutually_exclusive_group(required=True)
    poses.add_argument("--poses", type=int, metavar="N", help="number of random configurations")
    poses.add_argument(
        "--configurations",
        metavar="POSES.csv",
        help="measure exactly these configurations (the joint columns of a CSV, e.g. from "
        "modcal select-poses)",
    )
    add_random_error_arguments(sim, "placement")
    add_noise_arguments(sim, "added to the measurements")
    add_error_model_arguments(sim)
    sim.add_argument(
        "--device-frame",
        metavar="X,Y,Z,ROLL,PITCH,YAW",
        help="record the data in a device frame placed so in the robot's root frame (m, rad; "
        "URDF rpy); "
        "default: the root frame itself",
    )
    sim.add_argument(
        "--kit",
        metavar="KIT.yaml",
        help="ROBOT is an AIM with serials: the truth is it built from this kit's instances "
        "(no other "
        "errors are drawn)",
    )
    sim.add_argument(
        "--truth-out", metavar="URDF", help="write the true (perturbed) robot as URDF here"
    )
    add_simulated_compliance_arguments(sim)
    sim.add_argument(
        "--validation-poses",
        type=int,
        default=0,
        metavar="M",
        help="also simulate M held-out configurations (needs --validation-out)",
    )
    sim.add_argument("--validation-out", metavar="CSV", help="file for the held-out measurements")
    add_contact_simulation_arguments(sim)
    sim.add_argument(
        "-o", "--output", required=True, metavar="CSV", help="measurement file to write"
    )


def _add_identification_arguments(parser: argparse.ArgumentParser) -> None:
    """What calibrate and cross-validate share: the robot, the data, and every flag of a fit."""
    add_robot_arguments(parser)
    add_base_argument(parser)
    parser.add_argument("data", metavar="DATA.csv", help="measurements (CSV, see README)")
    add_error_model_arguments(parser)
    add_registration_arguments(parser)
    add_fit_arguments(parser)
    add_compliance_arguments(parser)
    add_data_unit_arguments(parser)


def _add_calibrate_command(commands: argparse._SubParsersAction) -> None:
    cal = commands.add_parser(
        "calibrate",
        help="identify the kinematic errors from measurements",
        epilog=EPILOG_CALIBRATE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_identification_arguments(cal)
    cal.add_argument(
        "--validate", metavar="VALID.csv", help="held-out measurements to score the result on"
    )
    cal.add_argument(
        "--plane",
        action="append",
        metavar="NAME=NX,NY,NZ,D",
        help="a contact file's plane known beforehand: n . p = d in the chain's base frame (m); "
        "default: each touched plane is estimated",
    )
    cal.add_argument(
        "--point",
        action="append",
        metavar="NAME=X,Y,Z",
        help="a contact file's fixed point known beforehand, in the chain's base frame (m)",
    )
    cal.add_argument("-o", "--output", metavar="URDF", help="calibrated URDF to write")
    cal.add_argument(
        "--in-device-frame",
        metavar="LINK",
        nargs="?",
        const="device",
        default=None,
        help="write the URDF with a new root link (default name 'device') that places the robot "
        "where the measurement device saw it (a world-rooted cell)",
    )
    cal.add_argument(
        "--in-place",
        action="store_true",
        help="write the calibrated URDF over ROBOT itself (atomically); inputs are kept otherwise",
    )
    cal.add_argument("--report", metavar="JSON", help="report to write (JSON)")
    cal.add_argument(
        "--overlay", metavar="YAML", help="per-joint origin changes to write (YAML, UR style)"
    )
    cal.add_argument(
        "--html",
        metavar="FILE",
        help="report page to write: summary, plots and the 3D view in one self-contained HTML file",
    )
    add_ros_output_arguments(cal)


EPILOG_CROSS_VALIDATE = """examples:
  modcal cross-validate robot.urdf tracker.csv --tool tool0 --measure position --folds 5 --repeats 2
  modcal cross-validate ur10 data.csv --tool tool0 --known-base --known-marker --folds 10 \\
      --report cv.json

Every fit takes the options given, as calibrate would; each held-out fold is scored through its
own fit's registration, so it never enters that fit.
"""


def _add_cross_validate_command(commands: argparse._SubParsersAction) -> None:
    cv = commands.add_parser(
        "cross-validate",
        help="held-out accuracy over K folds x R repeats of the data",
        epilog=EPILOG_CROSS_VALIDATE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_identification_arguments(cv)
    cv.add_argument(
        "--folds", type=int, default=5, metavar="K", help="folds of each shuffle (default 5)"
    )
    cv.add_argument(
        "--repeats", type=int, default=1, metavar="R", help="shuffles of the data (default 1)"
    )
    cv.add_argument(
        "--seed", type=seed, default=0, metavar="S", help="random seed of the shuffles (default 0)"
    )
    cv.add_argument("--report", metavar="JSON", help="every fit's figures and the summary (JSON)")


def _add_demo_command(commands: argparse._SubParsersAction) -> None:
    demo = commands.add_parser(
        "demo",
        help="the paper's SCARA from its AIM through calibration to a PNG, offline",
        epilog=EPILOG_DEMO,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    demo.add_argument(
        "--out", default="modcal_demo", metavar="DIR", help="output folder (default ./modcal_demo)"
    )
    demo.add_argument(
        "--seed", type=seed, default=0, metavar="S", help="random seed, an integer >= 0 (default 0)"
    )
    png = demo.add_mutually_exclusive_group()
    png.add_argument(
        "--png",
        dest="png",
        action="store_true",
        default=None,
        help="require the PNG (default: rendered when Chromium is installed)",
    )
    png.add_argument("--no-png", dest="png", action="store_false", help="skip the PNG")


def _add_evaluate_command(commands: argparse._SubParsersAction) -> None:
    ev = commands.add_parser(
        "evaluate",
        help="score a robot model on measurements (e.g. a calibrated URDF on held-out data)",
        epilog=EPILOG_EVALUATE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_robot_arguments(ev)
    add_base_argument(ev)
    ev.add_argument("data", metavar="DATA.csv", help="measurements (CSV, see README)")
    ev.add_argument(
        "--measure",
        choices=("pose", "position"),
        default=None,
        help="compare full poses or positions only (default: what the data hold)",
    )
    registration = ev.add_mutually_exclusive_group()
    registration.add_argument(
        "--registration",
        metavar="REPORT.json",
        help="see the data through the registration of a calibrate report (device frame, markers)",
    )
    registration.add_argument(
        "--fit-registration",
        action="store_true",
        help="fit the device frame and markers to the data first (the robot is kept)",
    )
    ev.add_argument(
        "--compliance-file",
        metavar="FILE",
        help="bend the joints by these compliances first (a compliance file or a calibrate "
        "report; default: the --registration report's, when it has them)",
    )
    add_payload_arguments(ev)
    add_data_unit_arguments(ev)
    ev.add_argument("--json", action="store_true", help="print the figures as JSON")


def _add_frames_command(commands: argparse._SubParsersAction) -> None:
    frames = commands.add_parser(
        "frames",
        help="list a robot's frames and the joints that move them, by chain",
        epilog=EPILOG_FRAMES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    frames.add_argument(
        "robot",
        metavar="ROBOT",
        help="URDF file, xacro file (name:=value arguments anywhere), AIM assembly file "
        "(.yaml/.json), or an example-robot-data name",
    )
    frames.add_argument(
        "--catalog",
        metavar="DIR",
        help="module catalog folder for AIM files (default: the packaged one)",
    )
    frames.add_argument(
        "--package-dir",
        action="append",
        default=None,
        metavar="DIR",
        help="folder to resolve package:// URIs and a xacro's $(find PKG) in (repeatable)",
    )
    add_lock_argument(frames)
