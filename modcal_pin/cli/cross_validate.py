"""``modcal cross-validate``: held-out accuracy of a calibration over K folds x R repeats."""

from __future__ import annotations

import argparse
import json

from ..engine.identify import Problem
from ..files import refuse_overwriting_inputs, write_all_atomic
from ..output.cross_validation import cross_validate
from .compliance import compliant_layout, payload_of
from .fit_options import identify_options
from .inputs import input_files, robot_layout
from .inputs import load_robot as _load_robot
from .inputs import read_data as _read_data


def _figure(spread: dict | None, scale: float, unit: str) -> str:
    if spread is None:
        return "none"
    return (
        f"mean {spread['mean'] * scale:.4g} {unit}, std {spread['std'] * scale:.3g}, "
        f"min {spread['min'] * scale:.4g}, max {spread['max'] * scale:.4g}"
    )


def run_cross_validate(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs([args.report], input_files(args, "robot", "data", "columns"))
    model = _load_robot(args)
    data = _read_data(args, args.data, model)
    measure = args.measure or data.measure
    layout = compliant_layout(
        args,
        model,
        robot_layout(args, model, offsets=args.model == "7", tool_block=args.known_marker),
    )
    problem = Problem(
        model, data, layout, measure, args.known_base, args.known_marker, payload_of(args)
    )
    found = cross_validate(
        problem, identify_options(args), folds=args.folds, repeats=args.repeats, seed=args.seed
    )
    if args.report:
        write_all_atomic([(args.report, json.dumps(found.as_dict(), indent=2) + "\n")])
    summary = found.summary()
    print(
        f"{model.name}: {args.folds}-fold cross-validation x {args.repeats} repeat(s), "
        f"{summary['n_fits']} fits on "
        f"{found.n_configurations} configurations ({summary['n_failed']} failed, "
        f"{summary['n_misfit']} misfit)"
    )
    print(f"held-out RMS position:       {_figure(summary['held_out_rms_position_m'], 1e3, 'mm')}")
    if summary["held_out_rms_orientation_rad"] is not None:
        print(
            "held-out RMS orientation:    "
            f"{_figure(summary['held_out_rms_orientation_rad'], 1e3, 'mrad')}"
        )
    print(
        f"largest joint-origin change: {_figure(summary['largest_origin_change_m'], 1e3, 'mm')}; "
        f"{_figure(summary['largest_origin_change_rad'], 1e3, 'mrad')}"
    )
    for fit in found.fits:
        if fit.error:
            print(f"  repeat {fit.repeat} fold {fit.fold} failed: {fit.error}")
    if args.report:
        print(f"wrote {args.report}")
    return 0
