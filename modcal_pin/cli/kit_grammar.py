"""The grammar of ``modcal calibrate-kit`` and ``modcal simulate-kit``: flags, help and examples."""

from __future__ import annotations

import argparse

from .arguments import add_data_unit_arguments, add_random_error_arguments
from .fit_options import add_solver_arguments

EPILOG_CALIBRATE_KIT = """examples:
  modcal simulate-kit examples/kit/order1.yaml examples/kit/order2.yaml -o truth_kit.yaml
  modcal simulate examples/kit/order1.yaml --kit truth_kit.yaml --tool c2_ee --poses 25 \\
      --device-frame 1,0.5,0,0,0,2 -o order1.csv
  modcal calibrate-kit --assembly examples/kit/order1.yaml order1.csv --assembly ... \\
      -o kit.yaml --report kit.json
  modcal aim2urdf examples/kit/order9.yaml --kit kit.yaml -o order9.urdf  # warns: not predictable
"""


def add_kit_commands(commands: argparse._SubParsersAction) -> None:
    """``modcal calibrate-kit`` and ``modcal simulate-kit``."""
    _add_calibrate_kit_command(commands)
    _add_simulate_kit_command(commands)


def _add_calibrate_kit_command(commands: argparse._SubParsersAction) -> None:
    fit = commands.add_parser(
        "calibrate-kit",
        help="fit the errors of module and connector instances to the "
        "measurements of several assemblies of them",
        epilog=EPILOG_CALIBRATE_KIT,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    fit.add_argument(
        "--assembly",
        action="append",
        nargs="+",
        required=True,
        metavar="FILE",
        help="AIM.yaml DATA.csv [VALID.csv]: an assembly with serials and its measurements of "
        "the leaf "
        "end-effector frames (in its own device frame); repeat per assembly",
    )
    fit.add_argument(
        "--kit", metavar="KIT.yaml", help="start from this kit (its covariance adds what it knew)"
    )
    fit.add_argument(
        "--catalog",
        metavar="DIR",
        help="module catalog: a folder of templates, or a Timor module set (modules.json, or "
        "a folder holding one); default: the packaged templates",
    )
    fit.add_argument(
        "--measure",
        choices=("pose", "position"),
        default=None,
        help="full poses or positions only (default: what the data hold)",
    )
    fit.add_argument(
        "--known-marker",
        action="store_true",
        help="the data measure the leaf end-effector frames themselves; default: each assembly's "
        "marker offsets are unknown and estimated",
    )
    add_solver_arguments(fit)
    add_data_unit_arguments(fit)
    fit.add_argument(
        "--suggest",
        nargs="+",
        default=[],
        metavar="AIM.yaml",
        help="candidate assemblies of the same instances: say which, measured next, would "
        "determine "
        "the most combinations the kit leaves free",
    )
    fit.add_argument(
        "-o", "--output", required=True, metavar="KIT.yaml", help="calibrated kit to write"
    )
    fit.add_argument("--report", metavar="JSON", help="report to write (JSON)")


def _add_simulate_kit_command(commands: argparse._SubParsersAction) -> None:
    sim = commands.add_parser(
        "simulate-kit",
        help="draw a random true kit for the serials of some assemblies",
        epilog=EPILOG_CALIBRATE_KIT,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sim.add_argument(
        "aim", nargs="+", metavar="AIM.yaml", help="assemblies whose serials get errors"
    )
    sim.add_argument(
        "--catalog",
        metavar="DIR",
        help="module catalog: a folder of templates, or a Timor module set (modules.json, or "
        "a folder holding one); default: the packaged templates",
    )
    add_random_error_arguments(sim, "socket and connector")
    sim.add_argument("-o", "--output", required=True, metavar="KIT.yaml", help="kit file to write")
