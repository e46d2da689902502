"""``modcal report`` and ``calibrate --html``: the calibration report as one self-contained HTML
page."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import TYPE_CHECKING

from ..exceptions import ModcalError
from ..files import refuse_overwriting_inputs
from ..view.chromium import PNG_SIGNATURE
from ..view.html import scene_html
from ..view.options import ViewOptions
from ..view.report_file import check_report, read_report
from ..view.report_page import report_page, write_report_page

if TYPE_CHECKING:
    from ..engine.contact_fit import ContactResult
    from ..engine.result import CalibrationResult
    from ..measurements.measurement_set import MeasurementSet
    from ..robot.model import KinematicModel

log = logging.getLogger("modcal_pin.cli")


def _view_file(path: str | None) -> tuple[str | None, bytes | None]:
    """A view written by ``modcal view``: (HTML text, None) or (None, PNG bytes)."""
    if path is None:
        return None, None
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise ModcalError(f"--view {path!r}: cannot read it ({err})") from None
    if data.startswith(PNG_SIGNATURE):
        return None, data
    text = data.decode("utf-8", "replace")
    if "<html" not in text.lower() or "MeshCat.Viewer" not in text:
        raise ModcalError(f"--view {path!r}: not a view written by `modcal view --html` or `--png`")
    return text, None


def run_report(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs([args.output], [args.report, args.view])
    report = read_report(args.report)
    view_html, view_png = _view_file(args.view)
    path, n_figures = write_report_page(args.output, report, view_html, view_png)
    size = path.stat().st_size / 1e6
    print(
        f"{report['model']}: report page with {n_figures} figures"
        f"{' and the 3D view' if args.view else ''}, {size:.2f} MB"
    )
    print(f"wrote {args.output}")
    return 0


def calibration_page(
    report: dict, model: KinematicModel, result: CalibrationResult, data: MeasurementSet
) -> str:
    """The page of a calibration just made, with its 3D view (nominal, calibrated, the data through
    the registration); without the view, and a warning, when it cannot be drawn."""
    options = ViewOptions(registration=result.registration.fitted)
    view_html = _view_or_none(model, result.fit.calibrated, data, options)
    return report_page(check_report(report), view_html)


def contact_calibration_page(report: dict, model: KinematicModel, result: ContactResult) -> str:
    """The page of a contact calibration just made, with its 3D view (nominal and calibrated;
    contacts measure no points to draw)."""
    view_html = _view_or_none(model, result.fit.calibrated, None, ViewOptions())
    return report_page(check_report(report), view_html)


def _view_or_none(
    model: KinematicModel,
    calibrated: KinematicModel,
    data: MeasurementSet | None,
    options: ViewOptions,
) -> str | None:
    """The 3D view's page, or None (and a warning) when it cannot be drawn."""
    try:
        return scene_html(model, calibrated, data, options)[0]
    except ModcalError as err:
        log.warning("the report page has no 3D view: %s", err)
        return None


def _rms_text(section: dict) -> str:
    before, after = section["before"]["rms_position_m"], section["after"]["rms_position_m"]
    return f"{before * 1e3:.4f} mm -> {after * 1e3:.4f} mm"


def view_marks(
    report_path: str | None, noise_mm: float | None
) -> tuple[float | None, tuple[str, ...]]:
    """For ``modcal view``: the noise sigma [m] to colour residuals against (``--noise-mm``, else
    the report's, stated or estimated), and the report's RMS figures as legend lines (none without a
    report)."""
    noise_m = None if noise_mm is None else noise_mm * 1e-3
    if report_path is None:
        return noise_m, ()
    try:
        report = json.loads(Path(report_path).read_text(encoding="utf-8"))
        lines = [f"report: calibration RMS position {_rms_text(report['calibration'])}"]
        if "validation" in report:
            lines.append(f"report: held-out RMS position {_rms_text(report['validation'])}")
        stated = (report.get("options") or {}).get("noise_m")
        if stated is None:  # estimated from the residuals: the first position group's
            estimated = (report.get("noise") or {}).get("estimated") or {}
            stated = next((v for k, v in estimated.items() if k.split(":")[0] == "position"), None)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ModcalError(
            f"--registration {report_path!r}: not a modcal calibrate report "
            f"({type(err).__name__}: {err})"
        ) from None
    return (noise_m if noise_m is not None else stated), tuple(lines)
