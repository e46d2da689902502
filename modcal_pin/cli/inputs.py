"""What the command line names: the robot, the measurement files read against it, and the numeric
flags checked before any work (a bad value is refused by its flag's own name and unit)."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Iterable
from pathlib import Path

from ..assembly.compiler import aim_to_urdf
from ..engine.error_model import ErrorLayout, error_layout, tool_carrier
from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from ..measurements.column_maps import read_column_map
from ..measurements.consistency import (
    DroppedRow,
    check_measurements,
    drop_out_of_limits,
    dropped_summary,
)
from ..measurements.contact_files import is_contact_file
from ..measurements.measurement_files import UNIT_DEFAULTS, CsvOptions, column_units, read_csv
from ..measurements.measurement_set import MeasurementSet
from ..robot.loading import from_urdf_text, load_model
from ..robot.locking import parse_lock
from ..robot.model import KinematicModel
from ..ros.xacro_input import is_argument, is_xacro, load_xacro, parse_arguments

AIM_SUFFIXES = (".yaml", ".yml", ".json")

# flag destination -> (lowest allowed value, whether that value itself is allowed, what the flag is)
LIMITS = {
    "poses": (1, True, "configurations"),
    "validation_poses": (0, True, "configurations"),
    "error_mm": (0.0, True, "mm"),
    "error_mrad": (0.0, True, "mrad"),
    "offset_mrad": (0.0, True, "mrad"),
    "noise_mm": (0.0, True, "mm"),
    "noise_mrad": (0.0, True, "mrad"),
    "tolerance_mm": (0.0, False, "mm"),
    "tolerance_mrad": (0.0, False, "mrad"),
    "max_iterations": (1, True, "iterations"),
    "max_std": (0.0, True, "m or rad; 0: no limit"),
    "accuracy_mm": (0.0, False, "mm"),
    "magnification": (0.0, False, "times"),
    "exaggeration": (0.0, False, "times"),
    "width": (1, True, "pixels"),
    "height": (1, True, "pixels"),
    "serve_for": (0.0, True, "s"),
    "choose": (1, True, "configurations"),
    "candidates": (1, True, "configurations"),
    "folds": (2, True, "folds"),
    "repeats": (1, True, "repeats"),
}
# where a command needs more: calibrate (and the planning of one) divides the residuals by the noise
STRICT = {
    command: {
        "noise_mm": "calibrate divides the residuals by it",
        "noise_mrad": "calibrate divides the residuals by it",
    }
    for command in ("calibrate", "calibrate-kit", "cross-validate", "select-poses", "score-poses")
}


def split_xacro_arguments(argv: Iterable[str]) -> tuple[list[str], list[str]]:
    """The command line apart from xacro's ``name:=value`` arguments (which may stand anywhere), and
    those."""
    argv = list(argv)
    return [a for a in argv if not is_argument(a)], [a for a in argv if is_argument(a)]


def xacro_arguments(args: argparse.Namespace) -> dict[str, str]:
    """The ``name:=value`` arguments of the command line (``args.xacro_args``) as a mapping."""
    return parse_arguments(getattr(args, "xacro_args", None) or ())


def check_flags(args: argparse.Namespace) -> None:
    """A ModcalError naming the flag (``--noise-mm -1``) when a numeric flag of ``args`` is out of
    range, or naming the ``name:=value`` arguments when ROBOT is no xacro file."""
    xacro_args = xacro_arguments(args)
    if xacro_args and not is_xacro(getattr(args, "robot", None) or ""):
        raise ModcalError(
            f"{' '.join(f'{k}:={v}' for k, v in xacro_args.items())}: name:=value arguments are "
            f"for a .xacro ROBOT; {getattr(args, 'robot', None) or args.command!r} is not one"
        )
    for dest, (lowest, inclusive, unit) in LIMITS.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        flag = "--" + dest.replace("_", "-")
        reason = STRICT.get(args.command, {}).get(dest)
        if reason:
            inclusive = False
        ok = math.isfinite(value) and (value >= lowest if inclusive else value > lowest)
        if not ok:
            bound = f"{'>=' if inclusive else '>'} {lowest:g}"
            why = f"; {reason}" if reason else ""
            raise ModcalError(f"{flag} {value:g}: it must be a finite number {bound} ({unit}){why}")


def input_files(args: argparse.Namespace, *names: str) -> list:
    """The input files the command line names (attributes ``names`` of ``args``, None where absent),
    with the files given as xacro ``name:=value`` arguments and the templates of a ``--catalog``
    folder: what no output may overwrite."""
    files = [getattr(args, name, None) for name in names]
    files += [
        value for value in xacro_arguments(args).values() if Path(value).is_file()
    ]  # kinematics_params:=...
    catalog = getattr(args, "catalog", None)
    if catalog and Path(catalog).is_dir():
        files += sorted(p for p in Path(catalog).iterdir() if p.is_file())
    return files


def load_robot(args: argparse.Namespace) -> KinematicModel:
    """The robot named on the command line: URDF file, xacro file (expanded with its ``name:=value``
    arguments, ``args.xacro_args``), AIM assembly file or example-robot-data name, with the joints
    of ``--lock`` locked, seen from the frame of ``--base`` when given."""
    return _robot(args).seen_from(getattr(args, "base", None))


def _robot(args: argparse.Namespace) -> KinematicModel:
    tool = getattr(args, "tool", None)
    frames = ",".join(tool) if tool else None
    lock = parse_lock(getattr(args, "lock", None))
    if is_xacro(args.robot):
        return load_xacro(args.robot, frames, xacro_arguments(args), args.package_dir, lock)
    if str(args.robot).lower().endswith(AIM_SUFFIXES):
        compiled = aim_to_urdf(args.robot, getattr(args, "catalog", None))
        return from_urdf_text(
            compiled.urdf, frames, args.package_dir, source=str(args.robot), lock=lock
        )
    return load_model(args.robot, frames, args.package_dir, lock)


def unit_options(args: argparse.Namespace) -> dict[str, str]:
    """The ``read_csv`` units the command line sets: each kind of column (``--position-units`` ...)
    its own, else its shorthand's (``--units``, ``--angle-units``); a kind neither sets is left out
    (the column map's or the default applies)."""
    return column_units(
        {
            "position_unit": args.position_units,
            "prismatic_unit": args.prismatic_units,
            "revolute_unit": args.revolute_units,
            "orientation_unit": args.orientation_units,
            "length_unit": args.units,
            "angle_unit": args.angle_units,
        }
    )


def read_data(
    args: argparse.Namespace, path: str | os.PathLike, model: KinematicModel
) -> MeasurementSet:
    """The measurements of :func:`read_data_dropping` (the dropped rows listed on stderr only)."""
    return read_data_dropping(args, path, model)[0]


def csv_options(args: argparse.Namespace, model: KinematicModel | None = None) -> CsvOptions:
    """How the command line says to read a CSV (units, column map, markers): a kind of column
    takes the command line's unit (:func:`unit_options`), else the column map's (its own key, else
    the map's shorthand), else SI; the prismatic joints are ``model``'s (none without)."""
    prismatic = (
        [j for j, kind in zip(model.joints, model.joint_kinds) if kind == "prismatic"]
        if model is not None
        else []
    )
    options = read_column_map(args.columns) if getattr(args, "columns", None) else {}
    options = {
        key: value for key, value in options.items() if key not in UNIT_DEFAULTS
    } | column_units(options)
    options |= unit_options(args)
    if getattr(args, "markers", None):
        options["markers"] = [m.strip() for m in args.markers.split(",") if m.strip()]
        if not options["markers"] or not all(
            m.isdigit() and int(m) >= 1 for m in options["markers"]
        ):
            raise ModcalError(
                f"--markers {args.markers!r}: give marker numbers 1, 2, ... separated by commas "
                "(the i of the columns xi, yi, zi)"
            )
    return CsvOptions(prismatic_joints=prismatic, **options)


def read_data_dropping(
    args: argparse.Namespace, path: str | os.PathLike, model: KinematicModel
) -> tuple[MeasurementSet, tuple[DroppedRow, ...]]:
    """A measurement file read as the command line says (:func:`csv_options`) and checked
    against the robot (:func:`modcal_pin.measurements.consistency.check_measurements`); errors name
    the file. With ``--drop-out-of-limits`` the rows with a joint past its limits are left out,
    listed on stderr and returned (else none are)."""
    options = csv_options(args, model)
    if is_contact_file(path, options):
        raise ModcalError(
            f"{path} is a contact file (a 'kind' column): only modcal calibrate takes contacts "
            "(--validate scores held-out touches)"
        )
    data = read_csv(path, options)
    dropped: tuple[DroppedRow, ...] = ()
    try:
        if getattr(args, "drop_out_of_limits", False):
            data, dropped = drop_out_of_limits(model, data)
            if dropped:
                print(f"modcal: warning: {path}: {dropped_summary(dropped)}", file=sys.stderr)
        check_measurements(model, data)
    except (InvalidValueError, UnknownNameError) as err:
        hint = (
            " (--drop-out-of-limits leaves such rows out)"
            if "beyond its limits" in str(err)
            else ""
        )
        raise type(err)(f"{path}: {err}{hint}") from None
    return data, dropped


def robot_layout(
    args: argparse.Namespace, model: KinematicModel, offsets: bool, tool_block: bool = True
) -> ErrorLayout:
    """The robot's error layout of the command line; says which measured frames have no mount for a
    tool block. ``tool_block`` False: no tool blocks (an estimated marker takes their place)."""
    if not tool_block or args.no_tool_block:
        return error_layout(model, offsets=offsets, tool=False)
    on_root = model.structure.frame_parent_joint[list(model.frame_ids)] == 0
    for frame, root in zip(model.frames, on_root):
        if tool_carrier(model, frame) is None and not (root and model.base is None):
            print(
                f"modcal: note: frame {frame!r} is the link of a movable joint (no fixed joint of "
                "its own), so it gets no tool block: it is taken as exactly that link's frame "
                "(no offset or tilt calibrated)",
                file=sys.stderr,
            )
    return error_layout(model, offsets=offsets, tool="auto")
