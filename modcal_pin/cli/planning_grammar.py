"""The grammar of ``modcal select-poses`` and ``modcal score-poses``: flags, help and examples."""

from __future__ import annotations

import argparse

from ..engine.defaults import CONTACT_MAX_STD, DEFAULT_MAX_STD
from .arguments import (
    add_base_argument,
    add_error_model_arguments,
    add_noise_arguments,
    add_registration_arguments,
    add_robot_arguments,
    seed,
)

# robot.collisions.DEFAULT_CLEARANCE_M in mm (that module loads Pinocchio; help must not)
DEFAULT_CLEARANCE_MM = 5.0

EPILOG_SELECT_POSES = """examples:
  modcal select-poses ur10 --tool tool0 --choose 15 --measure position -o poses.csv \\
      --report plan.json
  modcal select-poses panda --tool panda_hand --choose 20 --candidates 5000 --criterion I \\
      --joint-range panda_joint4=-2.5:-0.5 --workspace 0.2,0.8,-0.5,0.5,0.1,0.9 -o poses.csv
  modcal select-poses robot.urdf --tool tcp --choose 10 --keep measured.csv -o more_poses.csv
  modcal select-poses ur10 --tool tool0 --contacts flush --targets 3 --choose 30 \\
      --marker 0.01,0,0.1 --noise-mm 0.02 --noise-mrad 0.1 -o touches.csv --report plan.json
  modcal select-poses panda --tool panda_hand_tcp --contacts point --point S1=0.5,0.1,0.3 \\
      --point S2=0.4,-0.2,0.3 --choose 24 -o touches.csv

The chosen configurations are written as the joint columns of a measurement file; measure them, or
rehearse with 'modcal simulate ... --configurations poses.csv'. Every candidate is clear of the
robot itself by --clearance (the URDF's <collision> shapes; adjacent links, an --srdf's disabled
pairs and links touching at the zero configuration are not checked). The predicted accuracy
assumes the noise levels given and a calibration with the same error model (--model,
--known-base, ...).

With --contacts the candidates are touches found by inverse kinematics on the nominal robot: of
--plane/--point targets given (known to calibrate: give it the same flags), or of --targets planes
or points drawn with --seed (estimated by calibrate; the report lists them). The touches are
chosen for the directions calibrate will identify at --max-std (default {contact:g} for
contacts) first, then by --criterion D (log det within them, the default for contacts) or I
(predicted FK error). The file written is a contact file (kind, target, axis, distance_m and the
joint columns): make each touch and record the joint readings in place of the planned ones; that
file is what 'modcal calibrate' takes. Plane, flush and point rows need nothing else. Distance
rows are written with the bar's nominal length (--distance-mm): replace it with the calibrated
length of the bar used.
--keep, --table, --measure, --known-base, --joint-range and --workspace are for tracker plans.
""".replace("{contact:g}", f"{CONTACT_MAX_STD:g}")


EPILOG_SCORE_POSES = """examples:
  modcal score-poses ur10 poses.csv --tool tool0 --measure position
  modcal score-poses robot.urdf data.csv --tool tcp --known-base --known-marker --report score.json
  modcal score-poses panda poses.csv --tool panda_hand --srdf panda.srdf --clearance 10
  modcal score-poses ur10 touches.csv --tool tool0 --marker 0.01,0,0.1 --noise-mm 0.02

The rows that collide with the robot itself (or come closer than --clearance) are listed. A
contact file (a 'kind' column) is scored as calibrate will fit it: the directions identified at
--max-std (default {contact:g} for contacts) and those left out, the predicted FK error and
held-out contact residuals; its planes and points are estimated unless given (--plane, --point).
""".replace("{contact:g}", f"{CONTACT_MAX_STD:g}")


def _add_planning_arguments(parser: argparse.ArgumentParser) -> None:
    """The error model and noise of the calibration being planned (as calibrate will use them)."""
    parser.add_argument(
        "--model",
        choices=("6", "7"),
        default="6",
        help="the error model calibrate will use: 6 or 7 parameters per joint (default 6)",
    )
    add_error_model_arguments(parser)
    add_registration_arguments(parser)
    add_noise_arguments(parser, "the measurement noise, which calibrate weights the residuals by")
    parser.add_argument(
        "--max-std",
        type=float,
        default=None,
        metavar="S",
        help="calibrate's rule: directions the data determine no better than S (m or rad) are left "
        "at nominal; judged here at the noise stated (--noise-mm/--noise-mrad), which a plan's "
        f"residuals would show (default {DEFAULT_MAX_STD:g}, {CONTACT_MAX_STD:g} for contacts, "
        "as for calibrate)",
    )
    parser.add_argument(
        "--joint-range",
        action="append",
        default=[],
        metavar="JOINT=LOW:HIGH",
        help="draw JOINT only within [LOW, HIGH] (rad or m; repeatable)",
    )
    parser.add_argument(
        "--workspace",
        metavar="XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX",
        help="keep the measured frames inside this box of the robot's root frame (m)",
    )
    _add_self_collision_arguments(parser)
    _add_contact_arguments(parser)
    parser.add_argument(
        "--seed", type=seed, default=0, metavar="S", help="random seed, an integer >= 0 (default 0)"
    )
    parser.add_argument("--report", metavar="JSON", help="write the figures as JSON")


def _add_self_collision_arguments(parser: argparse.ArgumentParser) -> None:
    """How configurations are checked against the robot's own collision geometry."""
    parser.add_argument(
        "--clearance",
        default=f"{DEFAULT_CLEARANCE_MM:g}",
        metavar="MM",
        help="configurations in which two links of the URDF's collision geometry (not adjacent "
        "ones) come closer than MM millimetres count as self-colliding (default %(default)s; "
        "0: only contact)",
    )
    parser.add_argument(
        "--srdf",
        metavar="FILE",
        help="an SRDF whose <disable_collisions> link pairs are never checked (e.g. MoveIt's)",
    )
    parser.add_argument(
        "--no-self-collision",
        action="store_true",
        help="do not check configurations for self-collision",
    )


def _add_contact_arguments(parser: argparse.ArgumentParser) -> None:
    """What a plan of touches needs: the chain, the tool point, the known targets."""
    add_base_argument(parser)
    parser.add_argument(
        "--marker",
        metavar="X,Y,Z",
        help="contacts: the nominal tool point in the measured frame [m] (default its origin); "
        "calibrate estimates it unless --known-marker",
    )
    parser.add_argument(
        "--plane",
        action="append",
        metavar="NAME=NX,NY,NZ,D",
        help="contacts: a plane known beforehand, n . p = d in the chain's base frame (m), as "
        "calibrate takes it (repeatable)",
    )
    parser.add_argument(
        "--point",
        action="append",
        metavar="NAME=X,Y,Z",
        help="contacts: a fixed point known beforehand in the chain's base frame (m), as "
        "calibrate takes it (repeatable)",
    )


def _add_touch_arguments(parser: argparse.ArgumentParser) -> None:
    """What ``select-poses --contacts`` touches: the kind, drawn targets, flush axis, ballbar."""
    parser.add_argument(
        "--contacts",
        choices=("plane", "flush", "point", "distance"),
        help="plan touches instead of tracker poses: a point on a plane, flush on a plane, a "
        "fixed point (3 touches each at least), or ballbar pairs (--distance-mm)",
    )
    parser.add_argument(
        "--targets",
        type=int,
        default=None,
        metavar="N",
        help="contacts: draw N planes or points with --seed when none is given (default 3)",
    )
    parser.add_argument(
        "--axis",
        choices=("x", "-x", "y", "-y", "z", "-z"),
        default="-z",
        help="flush: the tool axis along the plane's normal (default -z: the tool points into it)",
    )
    parser.add_argument(
        "--distance-mm",
        type=float,
        metavar="L",
        help="distance: the ballbar's nominal length in mm (the file's distance_m, to be "
        "replaced by the bar's calibrated length)",
    )


def add_select_poses_command(commands: argparse._SubParsersAction) -> None:
    sel = commands.add_parser(
        "select-poses",
        help="choose the configurations to measure and predict the accuracy they give",
        epilog=EPILOG_SELECT_POSES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_robot_arguments(sel)
    sel.add_argument(
        "--choose", type=int, required=True, metavar="K", help="number of configurations to choose"
    )
    sel.add_argument(
        "--candidates",
        type=int,
        default=None,
        metavar="N",
        help="random candidates to choose from (default 2000; contacts: 600 touches or pairs)",
    )
    sel.add_argument(
        "--criterion",
        choices=("O1", "O2", "O3", "O4", "O5", "D", "I"),
        default=None,
        help="I: minimise the predicted model error after calibration (default); O1-O5 or D "
        "(log det): "
        "maximise that observability index; contacts: D (their default) or I, after the count "
        "of directions identified",
    )
    _add_touch_arguments(sel)
    sel.add_argument(
        "--keep",
        metavar="MEASURED.csv",
        help="configurations already measured (joint columns of a CSV): the K new ones add to them",
    )
    sel.add_argument(
        "--table",
        default="10,15,20,30,50",
        metavar="K1,K2,...",
        help="also predict for these numbers of poses (default 10,15,20,30,50; empty: none)",
    )
    _add_planning_arguments(sel)
    sel.add_argument(
        "-o", "--output", required=True, metavar="POSES.csv", help="configurations to write (CSV)"
    )


def add_score_poses_command(commands: argparse._SubParsersAction) -> None:
    score = commands.add_parser(
        "score-poses",
        help="observability indices and predicted accuracy of a set of "
        "configurations, before measuring",
        epilog=EPILOG_SCORE_POSES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_robot_arguments(score)
    score.add_argument(
        "poses_file", metavar="POSES.csv", help="configurations (the joint columns of a CSV)"
    )
    _add_planning_arguments(score)
