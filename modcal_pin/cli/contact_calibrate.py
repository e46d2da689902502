"""``modcal calibrate`` on a contact file (a ``kind`` column): the robot, its tool point and the
touched planes and points fitted without a tracker; the calibrated URDF, the report, the summary."""

from __future__ import annotations

import argparse
import json
import logging

import numpy as np

from .. import __version__
from ..engine.contact_fit import ContactProblem, ContactResult, contact_residuals, identify_contacts
from ..engine.contact_parameterisation import KnownTargets
from ..engine.defaults import CONTACT_MAX_STD
from ..engine.identify import Problem, evaluate
from ..engine.priors import Tolerances
from ..exceptions import ModcalError
from ..files import write_all_atomic
from ..measurements.consistency import check_measurements
from ..measurements.contact_files import read_touches
from ..measurements.measurement_files import CsvOptions
from ..output.calibration import calibration_between
from ..output.contact_rows import contact_rows_dict
from ..output.export import export_urdf
from ..output.origin_changes import contact_origin_changes
from ..output.overlay import overlay_yaml
from ..output.report import REPORT_VERSION, error_model_name, parameter_entries
from ..robot.model import KinematicModel
from .fit_options import identify_options
from .inputs import csv_options, load_robot, robot_layout
from .ros import contact_texts, ros_outputs
from .wording import millimetres

log = logging.getLogger("modcal_pin.cli")

NO_DEVICE_FRAME = (
    "--in-device-frame: a calibration from contacts alone has no device frame (its planes and "
    "points are in the chain's base frame); it places the URDF in a tracker's frame when the "
    "file also holds tracker rows"
)


NO_KEEP_STRUCTURE = (
    "--keep-structure: not for contact calibrations yet; it scores the moved calibration through "
    "a refitted tracker registration, and cannot refit planes, points and a tool point"
)


def run_contact_calibrate(args: argparse.Namespace) -> int:
    if getattr(args, "keep_structure", False):
        raise ModcalError(NO_KEEP_STRUCTURE)
    model = load_robot(args)
    ros = ros_outputs(args, model, args.ur_kinematics, args.xacro_overlay)
    options = csv_options(args, model)
    tracked, contacts = _read(args.data, model, options)
    if args.in_device_frame is not None and tracked is None:
        raise ModcalError(NO_DEVICE_FRAME)
    layout = robot_layout(args, model, offsets=args.model == "7")  # the tool mount turns the axis
    tracker = None
    if tracked is not None:  # rows without a kind: tracker rows, in the same problem
        tracker = Problem(model, tracked, layout, args.measure, args.known_base, args.known_marker)
    known = KnownTargets(known_planes(args.plane), known_points(args.point))
    problem = ContactProblem(model, contacts, layout, args.known_marker, known, tracker)
    fit_options = identify_options(args, CONTACT_MAX_STD)
    result = identify_contacts(problem, fit_options)
    held_out = _read(args.validate, model, options) if args.validate else None
    validation = _validation(result, args.validate, held_out)
    ros_texts, ros_report = contact_texts(ros, model, result)
    extra = {
        "source": model.source,
        "data_files": {"calibration": args.data, "validation": args.validate},
        "rows": contact_rows_dict(result, contacts, None if held_out is None else held_out[1]),
        **ros_report,
    }
    if result.fit.calibrated.rigid:
        changes = contact_origin_changes(result, fit_options.tolerances)
        extra["origin_changes"] = [c.as_dict() for c in changes]
    report = contact_report(result, validation, fit_options.tolerances, extra)
    texts = _outputs(args, model, result, report) + ros_texts
    write_all_atomic(texts)
    _print_summary(model.name, result, validation)
    for warning in result.warnings:
        log.warning("%s", warning)
    if texts:
        print("wrote " + ", ".join(str(path) for path, _ in texts))
    return 0


def _outputs(
    args: argparse.Namespace, model: KinematicModel, result: ContactResult, report: dict
) -> list[tuple[str, str]]:
    """(path, text) of the URDF (in the tracker's device frame with ``--in-device-frame``), the
    overlay, the report and the report page asked for."""
    fit, texts = result.fit, []
    if args.output:
        device = None
        if args.in_device_frame is not None and result.tracker is not None:
            device = result.tracker["registration"].base
        name = args.in_device_frame or "device"
        texts.append((args.output, export_urdf(model, fit.calibrated, fit.layout, device, name)))
    if args.overlay:
        texts.append((args.overlay, overlay_yaml(model, fit.calibrated, fit.layout)))
    if args.report:
        texts.append((args.report, json.dumps(report, indent=2) + "\n"))
    if args.html:
        from .report import contact_calibration_page

        texts.append((args.html, contact_calibration_page(report, model, result)))
    return texts


def _read(path: str, model: KinematicModel, options: CsvOptions) -> tuple:
    """A contact file's tracker rows (checked against the robot; None without) and contacts."""
    tracked, contacts = read_touches(path, options)
    if tracked is not None:
        try:
            check_measurements(model, tracked)
        except ModcalError as err:
            raise type(err)(f"{path}: {err}") from None
    return tracked, contacts


def _validation(result: ContactResult, path: str | None, held_out: tuple | None) -> dict | None:
    """Each contact kind's held-out RMS residual of ``--validate`` (``path``, read as
    ``held_out``) after and (``before``) by the nominal robot with its fitted targets, and its
    tracker rows' figures through the fitted registration (``tracker``) when it has some."""
    if path is None or held_out is None:
        return None
    tracked, contacts = held_out
    out = contact_residuals(result, contacts)
    out["before"] = contact_residuals(result, contacts, "before")
    if tracked is not None:
        if result.tracker is None:
            raise ModcalError(f"{path}: tracker rows, but the calibration had none")
        registration = result.tracker["registration"]
        out["tracker"] = evaluate(result.fit.calibrated, tracked, registration=registration)
    return out


def contact_report(
    result: ContactResult, validation: dict | None, tolerances: Tolerances, extra: dict
) -> dict:
    """The report of a contact calibration (SI): the robot's parameters with their std, the
    estimated planes, points and tool points (``registration``), each kind's RMS residual before
    and after (``calibration.contacts``) and on held-out contacts (``validation.before|after
    .contacts``),
    what the contacts cannot see (``unidentifiable``), the noise and how the fit ran, with each
    parameter's tolerance from ``tolerances``; ``extra`` (the robot's source, the data files, the
    per-touch ``rows``, ``origin_changes`` and the ROS sections) added as it is."""
    fit = result.fit
    out = {
        "report_version": REPORT_VERSION,
        "modcal_version": __version__,
        "measure": "contacts",
        "model": fit.nominal.name,
        "frames": list(fit.nominal.frames),
        "base_frame": fit.nominal.base,
        "error_model": error_model_name(fit.layout),
        "n_parameters": fit.n_parameters,
        "n_identifiable": result.n_identifiable,
        "n_equations": result.n_equations,
        **{k: v for k, v in result.convergence.items() if k != "step_norms"},
        "registration": {
            "planes": result.planes,
            "points": result.points,
            "markers": result.markers,
        },
        "calibration": {"contacts": result.residuals},
        "parameters": parameter_entries(fit, tolerances),
        "unidentifiable": [c.text for c in result.unidentifiable],
        "noise": result.noise,
        "units": "SI: lengths in m, angles in rad; planes n . p = offset_m in the chain's base "
        "frame",
    }
    if fit.calibrated.rigid:
        calibration = calibration_between(fit.nominal, fit.calibrated, fit.layout)
        out["calibrated_origins"] = calibration.as_dict()
        out["calibration_hash"] = calibration.hash
    if result.tracker is not None:
        out["calibration"]["tracker"] = {
            moment: result.tracker[moment].as_dict() for moment in ("before", "after")
        }
        out["registration"]["tracker"] = result.tracker["registration"].as_dict()
    if validation is not None:
        contacts = {k: v for k, v in validation.items() if k not in ("tracker", "before")}
        out["validation"] = {
            "before": {"contacts": validation["before"]},
            "after": {"contacts": contacts},
        }
        if "tracker" in validation:
            out["validation"]["after"]["tracker"] = validation["tracker"].as_dict()
    return {**out, **extra}


def _print_summary(name: str, result: ContactResult, validation: dict | None) -> None:
    convergence = result.convergence
    print(
        f"{name}: {result.n_identifiable} directions identifiable from {result.n_equations} "
        f"contact equations, {convergence['iterations']} iterations, "
        f"{'converged' if convergence['converged'] else 'NOT converged'} "
        f"({convergence['stop_reason']}), {convergence['time_s']:.3f} s"
    )
    if result.tracker is not None:
        before, after = result.tracker["before"], result.tracker["after"]
        line = (
            f"tracker rows: RMS position error {millimetres(before.rms_position_m)} -> "
            f"{millimetres(after.rms_position_m)}"
        )
        if validation is not None and "tracker" in validation:
            line += f"; held out {millimetres(validation['tracker'].rms_position_m)}"
        print(line)
    for kind, figures in result.residuals.items():
        line = (
            f"{kind} contacts: RMS distance {millimetres(figures['before']['rms_m'])} -> "
            f"{millimetres(figures['after']['rms_m'])}"
        )
        if "rms_rad" in figures["after"]:
            line += (
                f", tilt {figures['before']['rms_rad'] * 1e3:.4f} -> "
                f"{figures['after']['rms_rad'] * 1e3:.4f} mrad"
            )
        if validation is not None and kind in validation:
            line += f"; held out {millimetres(validation[kind]['rms_m'])}"
        print(line)
    for line in _target_lines(result):
        print(line)
    if result.unidentifiable:
        print(
            f"{len(result.unidentifiable)} combinations the contacts cannot see (the report's "
            "'unidentifiable'), e.g. " + "; ".join(c.text for c in result.unidentifiable[:3])
        )


def _target_lines(result: ContactResult) -> list[str]:
    """A line per estimated plane and point, with its std (mm, mrad; "in the gauge" where the
    contacts do not see it alone)."""
    lines = []
    for plane, entry in result.planes.items():
        normal = ", ".join(f"{v:.5f}" for v in entry["normal"])
        std, seen = entry["std"], entry["identifiable"]
        gauge = "" if seen["offset_m"] else " in the gauge"
        tilts = ", ".join(f"{v * 1e3:.2g}" for v in std["tilt_rad"])
        lines.append(
            f"plane {plane}: normal ({normal}), offset {entry['offset_m']:.5f} m (std: offset "
            f"{std['offset_m'] * 1e3:.2g} mm{gauge}, normal's tilts {tilts} mrad)"
        )
    for point, entry in result.points.items():
        std = ", ".join(f"{v * 1e3:.2g}" for v in entry["std_m"])
        lines.append(
            f"point {point}: ({', '.join(f'{v:.5f}' for v in entry['xyz'])}) m (std {std} mm)"
        )
    return lines


def _numbers(text: str, count: int, flag: str, form: str) -> tuple[str, np.ndarray]:
    name, _, values = text.partition("=")
    try:
        numbers = np.array([float(v) for v in values.split(",")])
    except ValueError:
        numbers = np.zeros(0)
    if not name.strip() or numbers.size != count or not np.all(np.isfinite(numbers)):
        raise ModcalError(f"{flag} {text!r}: give {form}")
    return name.strip(), numbers


def known_planes(texts: list[str] | None) -> dict:
    out = {}
    for text in texts or ():
        name, v = _numbers(text, 4, "--plane", "NAME=NX,NY,NZ,D (n . p = d, m)")
        if np.linalg.norm(v[:3]) < 1e-9:
            raise ModcalError(f"--plane {text!r}: the normal is zero")
        out[name] = (v[:3] / np.linalg.norm(v[:3]), float(v[3] / np.linalg.norm(v[:3])))
    return out


def known_points(texts: list[str] | None) -> dict:
    return dict(_numbers(text, 3, "--point", "NAME=X,Y,Z (m)") for text in texts or ())
