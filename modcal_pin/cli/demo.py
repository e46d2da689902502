"""``modcal demo``: the paper's SCARA from its AIM through calibration to a picture, offline.

Chen & Yang's Example 2 (a 7-module, 4-DOF SCARA) is compiled from its assembly incidence matrix,
given the paper's preset errors (1 mm and 2.5 mrad on every axis of every dyad, the virtual ones
too) as a rigid "real" robot, measured at random configurations with laser-tracker-like noise,
calibrated with the 6-parameter model plus a tool block, and written out: URDFs, data, report,
overlay, and the view as HTML and PNG.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from ..assembly.aim_files import load_assembly
from ..assembly.compiler import compile_assembly
from ..engine.error_geometry import ErrorParameters, apply_errors
from ..engine.error_model import error_layout
from ..engine.identify import ErrorStats, IdentifyOptions, Problem, evaluate, identify
from ..exceptions import ModcalError
from ..files import write_atomic
from ..measurements.measurement_files import write_csv
from ..measurements.probe import random_configurations
from ..output.export import calibrated_origins, calibration_hash, export_urdf
from ..output.overlay import overlay_yaml
from ..output.report import report_dict
from ..planning.simulate import simulate_measurements
from ..robot.loading import from_urdf_text
from ..view.chromium import chromium_available, find_chromium
from ..view.html import write_html
from ..view.options import ViewInfo, ViewOptions
from ..view.png import render_png

if TYPE_CHECKING:
    from ..assembly.compiler import CompiledAssembly
    from ..engine.error_model import ErrorLayout
    from ..engine.result import CalibrationResult
    from ..measurements.measurement_set import MeasurementSet
    from ..robot.model import KinematicModel

# The paper's Example 2 AIM, as in examples/paper_scara.yaml (rows v0..v6, columns e1..e6).
PAPER_SCARA = {
    "name": "paper_scara",
    "links": ["Lr1", "Lc1", "Lr1", "Lc1", "Lr1", "Lp2", "Lc2"],
    "joints": ["Jr1", "Jv1", "Jr1", "Jv1", "Jr2", "Jp3"],
    "aim": [
        ["(z,-y)", 0, 0, 0, 0, 0],
        ["(-x,y)", "(z,y)", 0, 0, 0, 0],
        [0, "(-y,x)", "(z,x)", 0, 0, 0],
        [0, 0, "(-z,x)", "(y,z)", 0, 0],
        [0, 0, 0, "(-x,-z)", "(z,x)", 0],
        [0, 0, 0, 0, "(-z,x)", "(z,x)"],
        [0, 0, 0, 0, 0, "(-z,x)"],
    ],
}
PRESET = (
    1e-3,
    1e-3,
    1e-3,
    2.5e-3,
    2.5e-3,
    2.5e-3,
)  # the paper's Example 2 errors [m, rad], every dyad
NOISE_M, NOISE_RAD = 0.01e-3, 0.05e-3  # tracker noise per axis
CALIBRATION_POSES, VALIDATION_POSES = 30, 100
VIEW = ViewOptions(
    configuration=(0.5, -0.5, 0.0, 0.1)
)  # the arm spread out, the prismatic stroke at 0.1 m


@dataclass(frozen=True)
class DemoResult:
    """What the demo did: files written (name -> path), the identification and its accuracy [m,
    rad]."""

    files: dict
    n_parameters: int
    n_identifiable: int
    iterations: int
    converged: bool
    time_s: float
    calibration: tuple[ErrorStats, ErrorStats]
    validation: tuple[ErrorStats, ErrorStats]
    noise_floor: ErrorStats
    view: ViewInfo | None


def _png_wanted(png: bool | None, say: Callable[[str], None]) -> bool:
    """Whether to render the PNG: as asked (failing now when Chromium is missing), else when it is
    installed."""
    if png is None:
        if chromium_available():
            return True
        say(
            "Chromium is not installed (apt-get install chromium): no PNG, the HTML view is written"
        )
        return False
    if png:
        find_chromium()  # fail before doing anything if the PNG cannot be rendered
    return png


DEMO_FILES = (
    "scara_aim.yaml",
    "scara.urdf",
    "truth.urdf",
    "data.csv",
    "valid.csv",
    "calibrated.urdf",
    "overlay.yaml",
    "report.json",
    "view.html",
    "view.png",
)


def _demo_folder(out_dir: str | os.PathLike) -> dict[str, Path]:
    """The demo's files in folder ``out_dir``, created if missing."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ModcalError(f"cannot create the demo folder {str(out)!r}: {err}") from None
    return {name: out / name for name in DEMO_FILES}


def _paper_scara(
    source: str,
) -> tuple[CompiledAssembly, KinematicModel, KinematicModel, ErrorLayout]:
    """The SCARA compiled from its AIM, its model, the "real" robot with the paper's preset errors
    on every dyad (the virtual joints Jv, e2 and e4, included) and the layout of those errors."""
    compiled = compile_assembly(load_assembly(PAPER_SCARA))
    model = from_urdf_text(compiled.urdf, compiled.leaf_frames, source=source)
    virtual = [d.name for d in compiled.dyads if d.type == "fixed"]
    truth_layout = error_layout(model, tool=False, fixed_joints=virtual)
    truth = apply_errors(
        model, ErrorParameters(truth_layout, np.tile(PRESET, len(truth_layout.blocks)))
    )
    return compiled, model, truth, truth_layout


def _calibrate(
    model: KinematicModel, truth: KinematicModel, data: MeasurementSet, held_out: MeasurementSet
) -> tuple[CalibrationResult, ErrorLayout, tuple[ErrorStats, ErrorStats], dict]:
    """The 6-parameter fit, its figures on the held-out poses and its report."""
    layout = error_layout(model, tool=True)
    # simulated in the robot's root frame, at the end-effector frame's origin: nothing to register
    result = identify(
        Problem(model, data, layout, known_base=True, known_marker=True),
        IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD),
    )
    validation = (evaluate(model, held_out), evaluate(result.fit.calibrated, held_out))
    digest = calibration_hash(calibrated_origins(model, result.fit.calibrated, layout))
    extra = {"calibration_hash": digest, "noise_floor": evaluate(truth, held_out).as_dict()}
    return result, layout, validation, report_dict(result, validation, extra)


def run_demo(
    out_dir: str | os.PathLike,
    seed: int = 0,
    png: bool | None = None,
    progress: Callable[[str], None] | None = None,
) -> DemoResult:
    """Run the demo into folder ``out_dir`` (created if missing). ``png``: True renders the PNG
    with Chromium (an error if it is missing), False skips it, None renders it when Chromium is
    installed."""
    say = progress or (lambda message: None)
    files = _demo_folder(out_dir)
    png = _png_wanted(png, say)
    rng = np.random.default_rng(seed)

    say("compiling the paper's SCARA from its assembly incidence matrix")
    compiled, model, truth, truth_layout = _paper_scara(str(files["scara.urdf"]))

    say(f"simulating {CALIBRATION_POSES} calibration and {VALIDATION_POSES} validation poses")
    data = simulate_measurements(
        truth, random_configurations(model, CALIBRATION_POSES, rng), rng, "pose", NOISE_M, NOISE_RAD
    )
    held_out = simulate_measurements(
        truth, random_configurations(model, VALIDATION_POSES, rng), rng, "pose", NOISE_M, NOISE_RAD
    )

    say("identifying the 6-parameter error model")
    result, layout, validation, report = _calibrate(model, truth, data, held_out)

    say("writing URDFs, data and report")
    write_atomic(
        files["scara_aim.yaml"],
        "# Chen & Yang 1997, Example 2: the SCARA's AIM\n"
        + yaml.safe_dump(PAPER_SCARA, sort_keys=False, default_flow_style=None),
    )
    write_atomic(files["scara.urdf"], compiled.urdf)
    write_atomic(files["truth.urdf"], export_urdf(model, truth, truth_layout))
    write_csv(files["data.csv"], data)
    write_csv(files["valid.csv"], held_out)
    write_atomic(files["calibrated.urdf"], export_urdf(model, result.fit.calibrated, layout))
    write_atomic(files["overlay.yaml"], overlay_yaml(model, result.fit.calibrated, layout))
    write_atomic(files["report.json"], json.dumps(report, indent=2) + "\n")

    say("drawing the view (HTML" + (", PNG with headless Chromium)" if png else ")"))
    view = write_html(files["view.html"], model, result.fit.calibrated, data, VIEW)
    if png:
        view = render_png(files["view.png"], model, result.fit.calibrated, data, VIEW)
    else:
        del files["view.png"]
    return DemoResult(
        {k: str(v) for k, v in files.items()},
        result.fit.n_parameters,
        result.statistics.n_identifiable,
        result.convergence.iterations,
        result.convergence.converged,
        result.convergence.time_s,
        (result.statistics.before, result.statistics.after),
        validation,
        evaluate(truth, held_out),
        view,
    )
