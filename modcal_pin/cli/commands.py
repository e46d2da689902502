"""What the ``modcal`` commands simulate, evaluate, view and demo do (the others have their own
``cli`` modules); :mod:`.entry` parses the command line, calls them and chooses the exit code."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..engine.error_geometry import apply_errors
from ..engine.error_model import ErrorLayout
from ..engine.identify import IdentifyOptions, Problem, evaluate, identify
from ..engine.registration import Registration
from ..exceptions import ModcalError
from ..files import refuse_overwriting_inputs, write_all_atomic
from ..measurements.configuration_files import read_configurations
from ..measurements.measurement_files import CsvOptions, csv_text, read_csv
from ..measurements.probe import random_configurations
from ..output.export import export_urdf
from ..planning.simulate import random_errors, simulate_measurements
from ..robot.loading import load_model
from ..robot.spatial import rpy_to_matrix
from ..view.html import write_html
from ..view.legend import sag_line
from ..view.options import ViewOptions
from ..view.png import render_png
from ..view.server import serve
from .compliance import (
    compliance_text,
    fitted_payload,
    payload_of,
    read_compliances,
    true_compliances,
)
from .demo import run_demo
from .inputs import input_files, robot_layout, unit_options
from .inputs import load_robot as _load_robot
from .inputs import read_data as _read_data
from .wording import millimetres

log = logging.getLogger("modcal_pin.cli")


def _device_frame(text: str | None) -> np.ndarray | None:
    """T_device_base from ``X,Y,Z,ROLL,PITCH,YAW`` (m, rad): where the device frame is in the root
    frame, inverted."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 6 or not np.all(np.isfinite(values)):
        raise ModcalError(
            f"--device-frame {text!r}: give six numbers X,Y,Z,ROLL,PITCH,YAW (m, rad)"
        )
    T_base_device = np.eye(4)
    T_base_device[:3, :3] = rpy_to_matrix(np.array(values[3:]))
    T_base_device[:3, 3] = values[:3]
    return np.linalg.inv(T_base_device)


def _simulated_truth(args: argparse.Namespace, model, rng: np.random.Generator):
    """The true robot of ``simulate``, its URDF text (None unless ``--truth-out``) and its number
    of error parameters."""
    if args.kit:  # the truth is the assembly built from the kit's instances
        from .kits import kit_truth

        return kit_truth(args)
    layout = robot_layout(args, model, offsets=args.offset_mrad > 0)
    truth = apply_errors(
        model,
        random_errors(
            layout, rng, args.error_mm * 1e-3, args.error_mrad * 1e-3, args.offset_mrad * 1e-3
        ),
    )
    return truth, export_urdf(model, truth, layout) if args.truth_out else None, layout.size


def _measurer(args: argparse.Namespace, model, truth, rng: np.random.Generator):
    """A function measuring ``truth`` at chain-joint values (bent by the true compliances, read
    by the encoders as commanded, in the device frame of ``--device-frame``), and those
    compliances (None without)."""
    device = _device_frame(args.device_frame)
    bending, payload = true_compliances(args, model, rng), payload_of(args)

    def measure_at(values):
        data = simulate_measurements(
            truth,
            values if bending is None else bending.deflected(model, values, payload),
            rng,
            args.measure or "pose",
            args.noise_mm * 1e-3,
            args.noise_mrad * 1e-3,
        )
        if bending is not None:
            data = data.with_joint_values(model.joints, values)
        if payload is not None:
            data = replace(data, payload_kg=np.full(len(data), payload.mass_kg))
        return data if device is None else data.transformed(device)

    return measure_at, bending


def run_simulate(args: argparse.Namespace) -> int:
    if args.contacts:
        from .contact_simulate import run_contact_simulate

        return run_contact_simulate(args)
    if args.contacts_out or args.marker or args.plan:
        raise ModcalError(
            "--contacts-out, --marker and --plan are for simulated contacts (--contacts)"
        )
    refuse_overwriting_inputs(
        [args.output, args.truth_out, args.validation_out, args.compliance_out],
        input_files(args, "robot", "configurations", "compliance_file"),
    )
    if args.validation_poses and not args.validation_out:
        raise ModcalError("--validation-poses needs --validation-out FILE")
    model = _load_robot(args)
    measure, device = args.measure or "pose", _device_frame(args.device_frame)
    rng = np.random.default_rng(args.seed)
    truth, truth_urdf, size = _simulated_truth(args, model, rng)
    measure_at, bending = _measurer(args, model, truth, rng)
    values = (
        read_configurations(args.configurations, model)
        if args.configurations
        else random_configurations(model, args.poses, rng)
    )
    data = measure_at(values)
    outputs = {args.output: data}
    if args.validation_poses:
        outputs[args.validation_out] = measure_at(
            random_configurations(model, args.validation_poses, rng)
        )
    texts = [(path, csv_text(measurements)) for path, measurements in outputs.items()]
    if args.truth_out:
        texts.append((args.truth_out, truth_urdf))
    if args.compliance_out:
        if bending is None:
            raise ModcalError("--compliance-out needs true compliances (--compliance-std or -file)")
        texts.append((args.compliance_out, compliance_text(bending)))
    stats = evaluate(
        model, data if device is None else data.transformed(np.linalg.inv(device)), measure
    )
    write_all_atomic(texts)  # last: whatever fails before leaves no file
    root = "the robot's root frame" if model.base is None else f"its frame {model.base!r}"
    where = root if device is None else "the device frame given"
    print(
        f"simulated {len(data)} {measure} measurements of {', '.join(model.frames)} on "
        f"{model.name} ({size} error parameters) in {where}; nominal model RMS error "
        f"{millimetres(stats.rms_position_m)}"
    )
    print(
        "wrote " + ", ".join(str(p) for p in [*outputs, args.truth_out, args.compliance_out] if p)
    )
    return 0


def _report_registration(path: str) -> Registration:
    """The registration written by ``modcal calibrate --report``."""
    try:
        with open(path, encoding="utf-8") as handle:
            section = json.load(handle)["registration"]
        return Registration(
            np.array(section["base"]["matrix"]),
            tuple(section["markers"]),
            np.array([m["matrix"] for m in section["markers"].values()]),
        )
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ModcalError(
            f"--registration {path!r}: not a modcal calibrate report with a 'registration' section "
            f"({type(err).__name__}: {err})"
        ) from None


def _evaluated_compliances(args: argparse.Namespace):
    """The compliances ``evaluate`` bends the joints with: ``--compliance-file``, else those of the
    ``--registration`` report when it has them, else None."""
    if args.compliance_file:
        return read_compliances(args.compliance_file)
    if args.registration:
        with contextlib.suppress(OSError, ValueError):
            with open(args.registration, encoding="utf-8") as handle:
                if "compliance" in json.load(handle):
                    return read_compliances(args.registration)
    return None


def run_evaluate(args: argparse.Namespace) -> int:
    model = _load_robot(args)
    data = _read_data(args, args.data, model)
    measure = args.measure or data.measure
    bending = _evaluated_compliances(args)
    if bending is not None:  # the model predicts from where gravity bent the joints
        data = bending.deflected_data(model, data, fitted_payload(args))
    if args.fit_registration:
        stats = identify(
            Problem(model, data, ErrorLayout(()), measure=measure), IdentifyOptions()
        ).statistics.after
    else:
        stats = evaluate(
            model,
            data,
            measure,
            _report_registration(args.registration) if args.registration else None,
        )
    if args.json:
        print(json.dumps(stats.as_dict()))
        return 0
    line = (
        f"{model.name} on {len(data)} measurements: RMS position error "
        f"{millimetres(stats.rms_position_m)}, max {millimetres(stats.max_position_m)}"
    )
    if stats.rms_orientation_rad is not None:
        line += f"; RMS orientation error {stats.rms_orientation_rad * 1e3:.4f} mrad"
    print(line)
    return 0


def run_view(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs(
        [args.html, args.png],
        input_files(
            args, "robot", "calibrated", "data", "columns", "registration", "compliance_file"
        ),
    )
    data = read_csv(args.data, CsvOptions.from_mapping(unit_options(args))) if args.data else None
    if not args.tool and data is not None and data.frames:
        args.tool = list(dict.fromkeys(data.frames))
    model = _load_robot(args)  # without --tool: the robot's last frame
    if data is not None:  # again, now that the prismatic joints (lengths) are known
        data = _read_data(args, args.data, model)
    calibrated = (
        load_model(args.calibrated, model.frames, args.package_dir, model.locked)
        if args.calibrated
        else None
    )
    configuration = None
    if args.configuration:
        try:
            configuration = tuple(float(v) for v in args.configuration.split(","))
        except ValueError:
            raise ModcalError(
                f"--configuration {args.configuration!r}: give comma-separated numbers, one per "
                f"chain joint ({', '.join(model.joints)})"
            ) from None
    options = _view_options(args, configuration, calibrated is not None)
    if args.html or args.png:
        if args.png:  # first: it is what can fail (Chromium), and then no HTML is left either
            print("rendering the PNG with headless Chromium ...", file=sys.stderr, flush=True)
            info = render_png(args.png, model, calibrated, data, options)
        if args.html:
            info = write_html(args.html, model, calibrated, data, options)
        _print_view(info)
        if info.deflection:
            print(sag_line(info))
        print("wrote " + ", ".join(p for p in (args.html, args.png) if p))
        return 0
    with _sigterm_as_exit(), serve(model, calibrated, data, options) as url:
        print(f"meshcat view at {url} (Ctrl-C to stop)", flush=True)
        try:
            time.sleep(args.serve_for if args.serve_for is not None else 10**9)
        except KeyboardInterrupt:
            pass
    print("view server stopped")
    return 0


def _view_options(
    args: argparse.Namespace, configuration: tuple[float, ...] | None, calibrated: bool
) -> ViewOptions:
    """The view's options from the command line: the registration, the noise and the report's
    lines, and the calibrated robot's compliances (``--compliance-file``, else the
    ``--registration`` report's) with the payload."""
    from .report import view_marks

    registration = _report_registration(args.registration) if args.registration else None
    noise_m, caption = view_marks(args.registration, args.noise_mm)
    compliance = _evaluated_compliances(args) if calibrated or args.compliance_file else None
    if compliance is not None and not calibrated:
        raise ModcalError(
            "--compliance-file gives the calibrated robot's compliances; give --calibrated too"
        )
    payload = fitted_payload(args) if compliance is not None else payload_of(args)
    if payload is not None and compliance is None:
        raise ModcalError(
            "--payload-kg/--payload-com load the calibrated robot's compliant joints; give "
            "--calibrated with a --registration report that has compliances, or --compliance-file"
        )
    return ViewOptions(
        configuration=configuration,
        magnification=args.magnification,
        registration=registration,
        exaggeration=args.exaggeration,
        width=args.width,
        height=args.height,
        pose_row=args.pose,
        noise_m=noise_m,
        caption=caption,
        compliance=compliance,
        payload=payload,
    )


@contextlib.contextmanager
def _sigterm_as_exit():
    """Inside: SIGTERM raises SystemExit, so the view server is shut down cleanly when modcal is
    stopped."""

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _print_view(info) -> None:
    parts = [
        f"configuration ({info.configuration_source}) "
        f"{', '.join(f'{v:.3f}' for v in info.configuration)}"
    ]
    if info.ghost:
        parts.append(f"ghost exaggerated x{info.exaggeration:g}")
    if info.n_points:
        parts.append(
            f"{info.n_points} points, residuals x{info.magnification:g} "
            f"(max {info.max_residual_m * 1e3:.3f} mm)"
        )
    print("; ".join(parts))


def run_demo_command(args: argparse.Namespace) -> int:
    started = time.perf_counter()

    def say(message: str) -> None:
        print(f"[{time.perf_counter() - started:5.1f} s] {message}", file=sys.stderr, flush=True)

    result = run_demo(args.out, seed=args.seed, png=args.png, progress=say)
    cal_before, cal_after = result.calibration
    val_before, val_after = result.validation
    print(
        f"paper SCARA (Chen & Yang 1997, Example 2): {result.n_identifiable} of "
        f"{result.n_parameters} parameters identifiable, {result.iterations} iterations, "
        f"{'converged' if result.converged else 'NOT converged'}, "
        f"identification {result.time_s:.3f} s"
    )
    print(
        f"RMS position error on {cal_before.n} calibration poses: "
        f"{millimetres(cal_before.rms_position_m)} -> {millimetres(cal_after.rms_position_m)}"
    )
    print(
        f"RMS position error on {val_before.n} held-out poses:    "
        f"{millimetres(val_before.rms_position_m)} -> {millimetres(val_after.rms_position_m)} "
        f"(noise floor {millimetres(result.noise_floor.rms_position_m)})"
    )
    if result.view is not None:
        print(
            f"view: ghost exaggerated x{result.view.exaggeration:g}, residuals "
            f"x{result.view.magnification:g}"
        )
    print(
        f"wrote {len(result.files)} files to {args.out} in {time.perf_counter() - started:.1f} s: "
        + ", ".join(Path(p).name for p in result.files.values())
    )
    return 0
