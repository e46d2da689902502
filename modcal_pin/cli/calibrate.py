"""``modcal calibrate``: identify a robot's errors from measurements and write what was found."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from ..engine.diagnostics import breakdown
from ..engine.identify import Problem, evaluate, identify
from ..exceptions import ModcalError
from ..files import refuse_overwriting_inputs, write_all_atomic
from ..measurements.contact_files import is_contact_file
from ..output.export import calibrated_origins, calibration_hash, export_urdf
from ..output.origin_changes import implausible_warning, origin_changes
from ..output.overlay import overlay_yaml
from ..output.report import breakdown_dict, compliance_dict, report_dict
from .compliance import compliant_layout, payload_of
from .fit_options import identify_options, noise_line, print_breakdown, refuse_misfit
from .inputs import AIM_SUFFIXES, csv_options, input_files, read_data_dropping, robot_layout
from .inputs import load_robot as _load_robot
from .inputs import read_data as _read_data
from .ros import calibrate_texts, keep_structure_result, ros_outputs
from .wording import in_flags, millimetres

log = logging.getLogger("modcal_pin.cli")


class _Progress:
    """Prints iteration progress on stderr once a run has taken longer than a couple of seconds."""

    def __init__(self, what: str, after_s: float = 2.0):
        self.what, self.after_s, self.started = what, after_s, time.perf_counter()

    def __call__(self, iteration: int, cost: float, step: float) -> None:
        if time.perf_counter() - self.started > self.after_s:
            print(
                f"{self.what}: iteration {iteration}, cost {cost:.6g}, step {step:.3g}",
                file=sys.stderr,
                flush=True,
            )


def _millimetre_triple(xyz) -> str:
    return "(" + ", ".join(f"{v * 1e3:.3f}" for v in xyz) + ") mm"


def _print_registration(result) -> None:
    parts = []
    if not result.registration.known_base:
        base = result.registration.fitted.base
        angle = float(np.arccos(np.clip((np.trace(base[:3, :3]) - 1) / 2, -1, 1)))
        seen = result.fit.nominal.base
        parts.append(
            f"device frame {np.linalg.norm(base[:3, 3]):.4f} m / {angle:.4f} rad from the "
            + ("robot's root" if seen is None else f"base frame {seen!r}")
        )
    if not result.registration.known_marker:
        parts += [
            f"marker {key} at {_millimetre_triple(M[:3, 3])}"
            for key, M in zip(result.registration.fitted.keys, result.registration.fitted.markers)
        ]
    if parts:
        print("registration (kept out of the URDF): " + "; ".join(parts))


def _warn_about(result) -> None:
    for warning in result.validation.warnings:
        log.warning("%s", in_flags(warning))
    if result.statistics.outliers:
        several = len(result.statistics.point_keys) > 1
        rows = ", ".join(
            f"{o.row} ({o.point})" if several else str(o.row)
            for o in result.statistics.outliers[:10]
        ) + (", ..." if len(result.statistics.outliers) > 10 else "")
        advice = (
            "try --loss huber or --loss cauchy, or drop them"
            if result.options.loss == "linear"
            else f"the {result.options.loss} loss down-weights them"
        )
        log.warning(
            "%d data row(s) look like outliers (0-based: %s; residuals in the report's "
            "'outliers'); %s",
            len(result.statistics.outliers),
            rows,
            advice,
        )


CALIBRATE_INPUTS = ("robot", "data", "validate", "columns", "ur_kinematics_in", "tolerances")


def _check_outputs(args) -> None:
    """The output paths checked (never an input, all writable); ``--in-place`` made ``-o ROBOT``."""
    others = [args.report, args.overlay, args.html, args.ur_kinematics, args.xacro_overlay]
    if args.in_place:
        if args.output:
            raise ModcalError("--in-place writes over ROBOT; it cannot be combined with -o")
        if not Path(args.robot).is_file() or str(args.robot).lower().endswith(
            (*AIM_SUFFIXES, ".xacro")
        ):
            raise ModcalError(
                f"--in-place needs ROBOT to be a URDF file; {args.robot!r} is not one"
            )
        refuse_overwriting_inputs(others, input_files(args, *CALIBRATE_INPUTS))
        args.output = args.robot
    else:
        refuse_overwriting_inputs([args.output, *others], input_files(args, *CALIBRATE_INPUTS))


def run_calibrate(args: argparse.Namespace) -> int:
    _check_outputs(args)
    if is_contact_file(args.data, csv_options(args)):
        from .contact_calibrate import run_contact_calibrate

        return run_contact_calibrate(args)
    if args.plane or args.point:
        raise ModcalError("--plane and --point are for contact files (a 'kind' column)")
    model = _load_robot(args)
    ros = ros_outputs(args, model, args.ur_kinematics, args.xacro_overlay)
    data, dropped = read_data_dropping(args, args.data, model)
    held_out = _read_data(args, args.validate, model) if args.validate else None
    measure = args.measure or data.measure
    layout = compliant_layout(
        args,
        model,
        robot_layout(args, model, offsets=args.model == "7", tool_block=args.known_marker),
    )
    options = identify_options(args)
    log.info("identifying %d parameters from %d measurements", layout.size, len(data))
    result = identify(
        Problem(
            model,
            data,
            layout,
            measure=measure,
            known_base=args.known_base,
            known_marker=args.known_marker,
            payload=payload_of(args),
        ),
        options,
        _Progress("identification"),
    )
    refuse_misfit(result, args.accept_misfit)
    result, kept = keep_structure_result(args, result, data, held_out, measure)
    validation, breakdowns = _validation(model, result, (data, held_out), measure)
    digest = (
        calibration_hash(calibrated_origins(model, result.fit.calibrated, layout))
        if model.source_urdf
        else None
    )
    ros_texts, ros_report = calibrate_texts(ros, model, result)
    report = report_dict(
        result,
        validation,
        {
            "calibration_hash": digest,
            "dropped_rows": [row.as_dict() for row in dropped],
            "data_files": {"calibration": args.data, "validation": args.validate},
            **ros_report,
            **kept,
        },
        data=data,
        held_out=held_out,
    )
    for section, parts in breakdowns.items():
        report[section].update(parts)
    write_all_atomic(_outputs(args, model, result, report, data) + ros_texts)
    _print_summary(args, model, result, validation, breakdowns)
    return 0


def _validation(model, result, data: tuple, measure: str) -> tuple:
    """The held-out figures before and after (None without held-out data) and the per-frame
    breakdowns of ``data`` (the calibration rows, the held-out rows or None)."""
    rows, held_out = data
    breakdowns = {"calibration": _breakdowns(model, result, rows, measure)}
    if held_out is None:
        return None, breakdowns
    validation = (
        evaluate(model, held_out, measure, result.registration.before),
        evaluate(
            result.fit.calibrated, result.fit.bent(held_out), measure, result.registration.fitted
        ),
    )
    breakdowns["validation"] = _breakdowns(model, result, held_out, measure)
    return validation, breakdowns


def _print_summary(args, model, result, validation, breakdowns: dict) -> None:
    """The fit's figures on stdout, its warnings on the log, and the files written."""
    layout = result.statistics.full_layout
    print(
        f"{model.name}: {result.statistics.n_identifiable} of {layout.size} parameters "
        f"identifiable ({layout.is_registration.sum()} of them registration), "
        f"{result.convergence.iterations} iterations, "
        f"{'converged' if result.convergence.converged else 'NOT converged'} "
        f"({result.convergence.stop_reason}), {result.convergence.time_s:.3f} s"
    )
    _print_registration(result)
    if noise_line(result):
        print(noise_line(result))
    print(
        f"calibration RMS position error {millimetres(result.statistics.before.rms_position_m)} -> "
        f"{millimetres(result.statistics.after.rms_position_m)} (nominal "
        "robot, registered -> calibrated)"
    )
    if validation is not None:
        print(
            f"validation RMS position error {millimetres(validation[0].rms_position_m)} -> "
            f"{millimetres(validation[1].rms_position_m)}"
        )
    for section, parts in breakdowns.items():
        print_breakdown(section, parts)
    _warn_about(result)
    warning = implausible_warning(origin_changes(result)) if result.fit.calibrated.rigid else None
    if warning:
        log.warning("%s", warning)
    written = [
        p
        for p in (
            args.output,
            args.overlay,
            args.report,
            args.html,
            args.xacro_overlay,
            args.ur_kinematics,
        )
        if p
    ]
    if written:
        print("wrote " + ", ".join(written))


def _outputs(args, model, result, report: dict, data) -> list[tuple[str, str]]:
    """(path, text) of every output asked for: calibrated URDF, overlay, report, report page."""
    layout = result.fit.layout
    device = None if args.in_device_frame is None else result.registration.fitted.base
    urdf_text = (
        export_urdf(model, result.fit.calibrated, layout, device, args.in_device_frame or "device")
        if args.output
        else None
    )
    registration = {
        "base": result.registration.fitted.base,
        "markers": dict(zip(result.registration.fitted.keys, result.registration.fitted.markers)),
    }
    overlay = (
        overlay_yaml(model, result.fit.calibrated, layout, registration, compliance_dict(result))
        if args.overlay
        else None
    )
    page = None
    if args.html:
        from .report import calibration_page

        page = calibration_page(report, model, result, data)
    texts = (
        (args.output, urdf_text),
        (args.overlay, overlay),
        (args.report, json.dumps(report, indent=2) + "\n"),
        (args.html, page),
    )
    return [(path, text) for path, text in texts if path and text is not None]


def _breakdowns(model, result, data, measure) -> dict:
    """Per frame and per marker figures of ``data`` before (nominal, registered) and after."""
    return breakdown_dict(
        breakdown(model, data, measure, result.registration.before),
        breakdown(
            result.fit.calibrated, result.fit.bent(data), measure, result.registration.fitted
        ),
    )
