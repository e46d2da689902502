"""Flag groups that several commands share: the robot, data units, error model, registration, noise,
seeds."""

from __future__ import annotations

import argparse


def seed(text: str) -> int:
    """argparse type of a random seed: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer >= 0")
    return value


def add_robot_arguments(parser: argparse.ArgumentParser, tool_help: str | None = None) -> None:
    parser.add_argument(
        "robot",
        metavar="ROBOT",
        help="URDF file, xacro file (.xacro, with name:=value arguments anywhere on the line), AIM "
        "assembly file (.yaml/.json), or an example-robot-data name such as ur10, panda",
    )
    parser.add_argument(
        "--catalog",
        metavar="DIR",
        help="module catalog folder for AIM files (default: the packaged one)",
    )
    parser.add_argument(
        "--tool",
        action="append",
        required=tool_help is None,
        metavar="FRAME",
        help=tool_help or "measured frame (repeat, or separate with commas, for several)",
    )
    parser.add_argument(
        "--package-dir",
        action="append",
        default=None,
        metavar="DIR",
        help="folder to resolve package:// URIs and a xacro's $(find PKG) in (repeatable)",
    )
    add_lock_argument(parser)


def add_base_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--base",
        metavar="FRAME",
        help="measure the --tool frames relative to this frame of the robot (a sole it stands on, "
        "a camera on its head); only the joints between them are calibrated (default: the root)",
    )


def add_lock_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--lock",
        action="append",
        default=None,
        metavar="JOINT[=VALUE]",
        help="hold a joint at a value for good, so it needs no data column and is not calibrated "
        "(a gripper, a floating or planar root): one number (rad or m), x,y,theta for a planar "
        "joint, x,y,z,roll,pitch,yaw for a floating one; JOINT alone: zero (repeatable)",
    )


def add_data_unit_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--position-units",
        choices=("m", "mm"),
        default=None,
        help="unit of the measured positions x, y, z (default: --units, the column map's, else m)",
    )
    parser.add_argument(
        "--prismatic-units",
        choices=("m", "mm"),
        default=None,
        help="unit of the prismatic joint columns (default: --units, the column map's, else m)",
    )
    parser.add_argument(
        "--revolute-units",
        choices=("rad", "deg"),
        default=None,
        help="unit of the revolute and continuous joint columns (default: --angle-units, the "
        "column map's, else rad)",
    )
    parser.add_argument(
        "--orientation-units",
        choices=("rad", "deg"),
        default=None,
        help="unit of the roll, pitch, yaw columns (default: --angle-units, the column map's, else "
        "rad)",
    )
    parser.add_argument(
        "--units",
        choices=("m", "mm"),
        default=None,
        help="shorthand: the unit of positions and prismatic joints alike, where their own option "
        "is not given",
    )
    parser.add_argument(
        "--angle-units",
        choices=("rad", "deg"),
        default=None,
        help="shorthand: the unit of revolute joints and roll, pitch, yaw alike, where their own "
        "option is not given",
    )
    parser.add_argument(
        "--columns",
        metavar="MAP.yaml",
        help="column map for a tracker export: file column names, units, markers "
        "(docs/measurements.md)",
    )
    parser.add_argument(
        "--markers",
        metavar="I,J,...",
        help="which indexed markers (x1,y1,z1 ...) of the data files to use (default: all)",
    )
    parser.add_argument(
        "--drop-out-of-limits",
        action="store_true",
        help="leave out (and list) the data rows with a joint past its URDF limits instead of "
        "refusing the file",
    )


def add_error_model_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--measure",
        choices=("pose", "position"),
        default=None,
        help="full poses or positions only (default: pose; calibrate: what the data hold)",
    )
    parser.add_argument(
        "--no-tool-block",
        action="store_true",
        help="do not model an error on the fixed joint carrying each measured frame",
    )


def add_registration_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--known-base",
        action="store_true",
        help="the data are in the robot's root frame (e.g. from modcal simulate), so the first "
        "joints' placements are calibrated; default: the device frame is unknown and estimated",
    )
    parser.add_argument(
        "--known-marker",
        action="store_true",
        help="the measured point is the measured frame's origin, so its mount gets a tool block; "
        "default: each marker's offset is unknown and estimated",
    )


def add_random_error_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """The seed and sizes of randomly drawn errors (``what``: the placements they perturb)."""
    parser.add_argument(
        "--seed", type=seed, default=0, metavar="S", help="random seed, an integer >= 0 (default 0)"
    )
    parser.add_argument(
        "--error-mm",
        type=float,
        default=1.0,
        metavar="E",
        help=f"std of the {what} translation errors in mm (default 1)",
    )
    parser.add_argument(
        "--error-mrad",
        type=float,
        default=1.0,
        metavar="E",
        help=f"std of the {what} rotation errors in mrad (default 1)",
    )
    parser.add_argument(
        "--offset-mrad",
        type=float,
        default=1.0,
        metavar="E",
        help="std of the joint offsets in mrad, prismatic offsets use --error-mm (default 1)",
    )


def add_noise_arguments(parser: argparse.ArgumentParser, role: str) -> None:
    parser.add_argument(
        "--noise-mm",
        type=float,
        default=0.05,
        metavar="S",
        help=f"position noise std per axis in mm ({role}; default 0.05)",
    )
    parser.add_argument(
        "--noise-mrad",
        type=float,
        default=0.1,
        metavar="S",
        help=f"orientation noise std per axis in mrad ({role}; default 0.1)",
    )


def add_payload_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--payload-kg",
        type=float,
        metavar="M",
        help="payload mass [kg] on the measured frame (rows with a payload_kg column carry their "
        "own)",
    )
    parser.add_argument(
        "--payload-com",
        metavar="X,Y,Z",
        help="the payload's centre of mass in the measured frame [m] (default 0,0,0)",
    )


def add_compliance_arguments(parser: argparse.ArgumentParser) -> None:
    """``--compliance`` and the payload, for calibrate and cross-validate."""
    parser.add_argument(
        "--compliance",
        metavar="all|JOINT,...",
        help="identify joint compliances with the geometry: each joint bends by -c tau under its "
        "gravity torque tau (URDF inertias; c in rad/(N m), m/N for prismatic joints)",
    )
    add_payload_arguments(parser)


def add_simulated_compliance_arguments(parser: argparse.ArgumentParser) -> None:
    """The true compliances of ``simulate``: drawn or read, and where they are written."""
    parser.add_argument(
        "--compliance",
        metavar="all|JOINT,...",
        help="joints that bend under gravity in the truth (with --compliance-std)",
    )
    parser.add_argument(
        "--compliance-std",
        type=float,
        metavar="C",
        help="true compliances drawn as |N(0, C)| [rad/(N m)] for the --compliance joints",
    )
    parser.add_argument(
        "--compliance-file",
        metavar="YAML",
        help="true compliances to use instead ({payload_frame: FRAME, joints: {JOINT: c}})",
    )
    parser.add_argument(
        "--compliance-out", metavar="YAML", help="write the true compliances here (to score a fit)"
    )
    add_payload_arguments(parser)


def add_contact_simulation_arguments(parser: argparse.ArgumentParser) -> None:
    """``simulate --contacts``: touches instead of a tracker, their targets and tool point."""
    parser.add_argument(
        "--contacts",
        choices=("plane", "flush", "point", "distance"),
        help="simulate touches instead of a tracker: --poses touches of each of --targets planes, "
        "points or ballbar pairs, found by IK on the true robot; the noise is where each touch "
        "meets its target",
    )
    parser.add_argument(
        "--targets", type=int, default=3, metavar="N", help="planes, points or bars (default 3)"
    )
    parser.add_argument(
        "--marker",
        metavar="X,Y,Z",
        help="the true tool point in the measured frame [m] (contacts; default its origin)",
    )
    parser.add_argument(
        "--contacts-out", metavar="JSON", help="write the true planes, points and bar lengths here"
    )
    parser.add_argument(
        "--plan",
        metavar="PLAN.json",
        help="with --contacts and --configurations TOUCHES.csv: rehearse a select-poses "
        "--contacts plan, its report giving the targets and the tool point; the true robot "
        "makes each planned touch",
    )
