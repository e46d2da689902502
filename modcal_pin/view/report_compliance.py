"""The report page's joint-compliance section: per compliant joint its compliance with std and
unit (and the stiffness it means), and the joints the data could not tell from the geometry.

The report holds no gravity torques, so the page does not state a deflection; ``modcal view`` with
the report draws the sag at any configuration and says it per joint.
"""

from __future__ import annotations

import html

from ..engine.compliance import JointCompliances
from ..exceptions import InvalidValueError

STIFFNESS_UNITS = {"rad/(N m)": "N m/rad", "m/N": "N/m"}


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def check_compliance(report: dict, name: str) -> None:
    """A report's ``compliance`` section, when it has one, is ``{payload_frame, joints: {joint:
    c}, std: {joint: std}, unidentifiable: [joint]}``; else an :class:`InvalidValueError`."""
    section = report.get("compliance")
    if section is None:
        return
    JointCompliances.from_mapping(section, f"{name}: compliance")
    std, unseen = section.get("std", {}), section.get("unidentifiable", [])
    if not isinstance(std, dict) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in std.values()
    ):
        raise InvalidValueError(f"{name}: compliance.std must map joints to numbers; got {std!r}")
    if not isinstance(unseen, list) or not all(isinstance(j, str) for j in unseen):
        raise InvalidValueError(
            f"{name}: compliance.unidentifiable must list joint names; got {unseen!r}"
        )


def _units(report: dict) -> dict[str, str]:
    """Each compliant joint's unit, from its parameter (``JOINT.c``) in the report."""
    return {
        p["name"][: -len(".c")]: p["unit"]
        for p in report.get("parameters") or []
        if isinstance(p, dict) and str(p.get("name", "")).endswith(".c") and "unit" in p
    }


def _row(joint: str, value: float, std: float | None, unit: str) -> str:
    stiffness = f"{1.0 / value:.4g} {STIFFNESS_UNITS.get(unit, '')}" if value > 0 else ""
    cells = (joint, f"{value:.4g}", "" if std is None else f"{std:.3g}", unit, stiffness)
    return "<tr>" + "".join(f"<td>{_e(c)}</td>" for c in cells) + "</tr>"


def compliance_section(report: dict) -> str:
    """The section (HTML), empty when the report has no ``compliance``."""
    section = report.get("compliance")
    if not section:
        return ""
    units, std = _units(report), section.get("std") or {}
    rows = [
        _row(joint, float(value), std.get(joint), units.get(joint, ""))
        for joint, value in section["joints"].items()
    ]
    rows += [
        f'<tr class="unidentifiable"><td>{_e(joint)}</td><td colspan="4">not identified: the '
        "data cannot tell it from the geometry (its gravity torque never changed, or is "
        "zero)</td></tr>"
        for joint in section.get("unidentifiable") or []
    ]
    head = (
        "<tr><th>joint</th><th>compliance c</th><th>std</th><th>unit</th>"
        "<th>stiffness 1/c</th></tr>"
    )
    return (
        '<section id="compliance"><h2>Joint compliance</h2>'
        f"<p>Each compliant joint bends by -c &tau;(q) under its gravity torque &tau; (the URDF's "
        f"inertias; a payload's centre of mass in frame {_e(section['payload_frame'])}). The "
        "calibrated URDF is the unloaded geometry: it predicts a measurement at the bent joint "
        "values. The report holds no torques, so no deflection is stated here; "
        "<code>modcal view</code> with this report draws the sag at any data row.</p>"
        f'<table class="compliance">{head}{"".join(rows)}</table>'
        + (f"<p>{_e(section['units'])}</p>" if section.get("units") else "")
        + "</section>"
    )
