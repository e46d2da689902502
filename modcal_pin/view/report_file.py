"""A calibration report JSON read back for the report page: checked for its version and for the
keys the page needs, so that a truncated file or another program's JSON is one clear error."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..exceptions import InvalidValueError, ModcalError
from ..output.report import REPORT_VERSION
from .report_compliance import check_compliance

SHARED = (  # what every report the page reads holds
    "model",
    "measure",
    "n_parameters",
    "n_identifiable",
    "iterations",
    "converged",
    "calibration",
    "parameters",
)
REQUIRED = SHARED + ("singular_values",)  # a tracker calibration's
CONTACT_REQUIRED = SHARED + ("registration",)  # a contact calibration's


def _check_contacts(report: dict, name: str) -> None:
    """A contact report's ``calibration.contacts``: each kind's RMS distance before and after."""
    kinds = (report["calibration"] or {}).get("contacts")
    if not isinstance(kinds, dict) or not kinds:
        raise InvalidValueError(
            f"{name} lacks calibration.contacts; not a complete modcal contact calibration report"
        )
    for kind, stages in kinds.items():
        for stage in ("before", "after"):
            if "rms_m" not in ((stages or {}).get(stage) or {}):
                raise InvalidValueError(
                    f"{name} lacks calibration.contacts.{kind}.{stage}.rms_m; not a complete "
                    "modcal contact calibration report"
                )


def check_report(report: object, name: str = "the report") -> dict:
    """``report`` if it is a calibration report of this version with the keys the page reads; else
    an :class:`InvalidValueError` naming what is wrong."""
    if not isinstance(report, dict):
        raise InvalidValueError(
            f"{name} holds a JSON {type(report).__name__}, not a modcal calibrate report "
            "(a JSON object)"
        )
    version = report.get("report_version")
    if version != REPORT_VERSION:
        found = "no report_version" if version is None else f"report_version {version!r}"
        raise InvalidValueError(
            f"{name} has {found}; this modcal reads report_version {REPORT_VERSION} "
            "(write it again with this modcal's `calibrate --report`)"
        )
    contacts = report.get("measure") == "contacts"
    missing = [key for key in (CONTACT_REQUIRED if contacts else REQUIRED) if key not in report]
    if missing:
        raise InvalidValueError(
            f"{name} lacks {', '.join(missing)}; not a complete modcal calibrate report"
        )
    if contacts:
        _check_contacts(report, name)
        return report
    for stage in ("before", "after"):
        if "rms_position_m" not in (report["calibration"] or {}).get(stage, {}):
            raise InvalidValueError(
                f"{name} lacks calibration.{stage}.rms_position_m; not a complete modcal "
                "calibrate report"
            )
    check_compliance(report, name)
    return report


def read_report(path: str | os.PathLike) -> dict:
    """The calibration report at ``path`` (``modcal calibrate --report``), checked by
    :func:`check_report`."""
    name = repr(str(path))
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read the report {name}: {err}") from None
    try:
        report = json.loads(text)
    except json.JSONDecodeError as err:
        what = "truncated" if err.pos >= len(text.rstrip()) else "not valid JSON"
        raise InvalidValueError(
            f"the report {name} is {what} (line {err.lineno}, column {err.colno}: {err.msg})"
        ) from None
    return check_report(report, f"the report {name}")
