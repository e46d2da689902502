"""The report page of a contact calibration (``measure: "contacts"``): per contact kind its
residuals before and after and held out, the planes, points and tool points estimated, the figures
of the per-touch residuals, the parameters and what the contacts cannot see, each joint origin's
change and the 3D view.

Distances are written in mm and tilts in mrad as the command line prints them, so the page and the
terminal can be compared digit for digit. The shared pieces (style, origin changes, the 3D view,
parameter tables) are those of the tracker page.
"""

from __future__ import annotations

import html

import numpy as np

from . import plots
from .report_parts import Figure, figure_html, origin_change_figure, page_html, view_block
from .report_sections import (
    facts_table,
    generic_sections,
    list_html,
    millimetres,
    milliradians,
    parameter_table,
    run_facts,
    stats_table,
)

KIND_TITLES = {
    "plane": "tool point on a plane",
    "flush": "flush with a plane",
    "point": "fixed point",
    "distance": "known distance",
}


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def _cells(cells: list) -> str:
    return "<tr>" + "".join(f"<td>{_e(c)}</td>" for c in cells) + "</tr>"


def _touches(report: dict, section: str, kind: str) -> str:
    """The number of touches (pairs for distances) of ``kind`` in the ``rows`` section."""
    part = ((report.get("rows") or {}).get(section) or {}).get(kind)
    return "" if part is None else str(part["n"])


def _figures_cells(figures: dict | None) -> list[str]:
    if not figures:
        return ["", ""]
    tilt = figures.get("rms_rad")
    return [millimetres(figures["rms_m"]), "" if tilt is None else milliradians(tilt)]


NOMINAL = "nominal, targets fitted to it"


def contact_error_table(report: dict) -> str:
    """Per kind: RMS distance and (flush) tilt before, after and held out."""
    head = (
        "<tr><th>kind</th><th>data</th><th>robot</th><th>touches</th><th>RMS distance</th>"
        "<th>RMS tilt</th></tr>"
    )
    validation = report.get("validation") or {}
    held = (validation.get("after") or {}).get("contacts") or {}
    held_before = (validation.get("before") or {}).get("contacts") or {}
    body = []
    for kind, stages in report["calibration"]["contacts"].items():
        what = f"{kind} ({KIND_TITLES.get(kind, kind)})"
        n = _touches(report, "calibration", kind)
        for stage, robot in (("before", NOMINAL), ("after", "calibrated")):
            body.append(_cells([what, "calibration", robot, n, *_figures_cells(stages[stage])]))
        n_held = _touches(report, "validation", kind)
        for figures, robot in ((held_before.get(kind), NOMINAL), (held.get(kind), "calibrated")):
            if figures is not None:
                body.append(_cells([what, "held-out", robot, n_held, *_figures_cells(figures)]))
    return f'<table class="contact-errors">{head}{"".join(body)}</table>'


def tracker_table(report: dict) -> str:
    """The tracker rows' figures when the file mixed them in (empty without)."""
    tracker = report["calibration"].get("tracker")
    if not tracker:
        return ""
    held = ((report.get("validation") or {}).get("after") or {}).get("tracker")
    sections = {"calibration": tracker, "validation": None if held is None else {"after": held}}
    return "<h3>Tracker rows in the same fit</h3>" + stats_table(sections, "tracker-errors")


def _target_counts(report: dict) -> dict[str, int]:
    """How often each target was touched in the calibration rows."""
    counts: dict[str, int] = {}
    for part in ((report.get("rows") or {}).get("calibration") or {}).values():
        for target in part["target"]:
            counts[target] = counts.get(target, 0) + 1
    return counts


GAUGE = " (in the gauge)"  # a std the contacts give only with a gauge (not seen alone)


def _std(value: float | None, seen: bool | None, unit: str) -> str:
    """A std in mm or mrad to 3 significant digits, marked when not seen alone; "" when the
    report has none (a known target, an older report)."""
    if value is None:
        return ""
    return f"{value * 1e3:.3g} {unit}" + ("" if seen is None or seen else GAUGE)


def _plane_rows(planes: dict, counts: dict) -> str:
    out = []
    for name, p in planes.items():
        std, seen = p.get("std") or {}, p.get("identifiable") or {}
        tilts = [
            _std(v, s, "mrad")
            for v, s in zip(std.get("tilt_rad", []), seen.get("tilt_rad", [None, None]))
        ]
        out.append(
            _cells(
                [
                    name,
                    ", ".join(f"{v:.6f}" for v in p["normal"]),
                    "; ".join(tilts),
                    millimetres(p["offset_m"]),
                    _std(std.get("offset_m"), seen.get("offset_m"), "mm"),
                    counts.get(name, ""),
                ]
            )
        )
    return "".join(out)


def _xyz_cells(entry: dict) -> list[str]:
    """x, y, z [mm] and their std (blank without)."""
    std = entry.get("std_m") or [None] * 3
    seen = entry.get("identifiable") or [None] * 3
    return [
        *(millimetres(v) for v in entry["xyz"]),
        *(_std(v, s, "mm") for v, s in zip(std, seen)),
    ]


XYZ_HEAD = "<th>x</th><th>y</th><th>z</th><th>std x</th><th>std y</th><th>std z</th>"


def targets_html(report: dict) -> str:
    """The planes (unit normal, its tilts' std, offset and its std), points and tool points the
    calibration estimated, with their std."""
    registration, counts = report["registration"], _target_counts(report)
    parts = []
    planes = registration.get("planes") or {}
    if planes:
        head = (
            "<tr><th>plane</th><th>normal n</th><th>std of its tilts</th><th>offset d</th>"
            "<th>std d</th><th>touches</th></tr>"
        )
        rows = _plane_rows(planes, counts)
        parts.append(f'<h3>Planes (n . p = d)</h3><table class="planes">{head}{rows}</table>')
    points = registration.get("points") or {}
    if points:
        rows = "".join(
            _cells([name, *_xyz_cells(p), counts.get(name, "")]) for name, p in points.items()
        )
        head = f"<tr><th>point</th>{XYZ_HEAD}<th>touches</th></tr>"
        parts.append(f'<h3>Fixed points</h3><table class="points">{head}{rows}</table>')
    markers = registration.get("markers") or {}
    rows = "".join(_cells([name, *_xyz_cells(m)]) for name, m in markers.items())
    parts.append(
        "<h3>Tool point (the touching tip, in the measured frame)</h3>"
        f'<table class="markers"><tr><th>frame</th>{XYZ_HEAD}</tr>{rows}</table>'
    )
    return (
        "<p>In the chain's base frame"
        + (f" ({_e(report['base_frame'])})" if report.get("base_frame") else "")
        + ". Standard deviations from the fit's covariance (first order): a plane's normal by "
        "its two tilts about the principal axes of their covariance, the larger first, and its "
        "offset d (the tilts' lever arm about the base frame's origin included); a point's and "
        "the tool point's per axis (the tool point's in the measured frame). A std marked "
        f"<em>{_e(GAUGE.strip())}</em> is of a quantity the contacts do not see alone (a plane's "
        "offset against the tool's length along its normal): it holds with the gauge named in "
        "the combinations under Parameters. A blank std: known beforehand.</p>" + "".join(parts)
    )


def _noise_text(report: dict) -> str:
    noise = report.get("noise") or {}
    parts = []
    given = noise.get("given") or {}
    if given:
        parts.append("stated: " + ", ".join(f"{k} {_noise_value(k, v)}" for k, v in given.items()))
    estimated = noise.get("estimated") or {}
    if estimated:
        parts.append(
            "estimated from the residuals: "
            + ", ".join(f"{k} {_noise_value(k, v)}" for k, v in estimated.items())
        )
    return "; ".join(parts) or "not recorded"


def _noise_value(name: str, value: object) -> str:
    if not isinstance(value, (int, float)):
        return str(value)
    return milliradians(value) if name.startswith("orientation") else millimetres(value)


def contact_summary_html(report: dict) -> str:
    """The key facts: robot, chain, data, touches per kind, identifiable, noise, convergence."""
    files = report.get("data_files") or {}
    kinds = report["calibration"]["contacts"]
    touches = ", ".join(f"{kind} {_touches(report, 'calibration', kind) or '?'}" for kind in kinds)
    alone = sum(1 for p in report["parameters"] if p.get("identifiable"))
    facts = [
        ("robot", f"{report['model']} ({report.get('source', '')})"),
        ("measured frames", ", ".join(report.get("frames", []))),
        ("chain from", report.get("base_frame") or "the robot's root"),
        ("data files", ", ".join(f"{k}: {v}" for k, v in files.items() if v) or "not recorded"),
        ("touches", touches + (" (distances: pairs)" if "distance" in kinds else "")),
        ("measure", f"contacts, {report.get('error_model', '')}"),
        (
            "identifiable",
            f"{report['n_identifiable']} directions identified (planes, points and tool point "
            f"included), {alone} of the {report['n_parameters']} robot error parameters "
            f"identifiable alone; {report.get('n_equations', '?')} equations",
        ),
        ("noise", _noise_text(report)),
        *run_facts(report),
    ]
    return facts_table(facts)


def _before(part: dict, key: str) -> np.ndarray | None:
    """A per-touch residual list before calibration [m or rad] as lengths in mm or mrad (None
    when absent: an older report has no ``_before``)."""
    values = part.get(key)
    return None if values is None else 1e3 * np.abs(np.asarray(values, dtype=float))


def _quantities(kind: str, part: dict) -> tuple[plots.Quantity, ...]:
    """A kind's residual lengths per touch before and after calibration (mm, mrad) as plot
    quantities."""
    if kind == "point":
        after = 1e3 * np.asarray(part["point_m"])
        return (plots.Quantity("distance", "mm", _before(part, "point_before_m"), after, 3),)
    label = "length error" if kind == "distance" else "distance"
    after = 1e3 * np.abs(part["distance_m"])
    out = [plots.Quantity(label, "mm", _before(part, "distance_before_m"), after, 1)]
    if "tilt_rad" in part:
        after = 1e3 * np.asarray(part["tilt_rad"])
        out.append(plots.Quantity("tilt", "mrad", _before(part, "tilt_before_rad"), after, 2))
    return tuple(out)


def kind_sets(report: dict, kind: str) -> list[plots.RowSet]:
    """The calibration (and held-out) touches of ``kind`` in the report's ``rows``."""
    rows, out = report.get("rows") or {}, []
    for key, name in (("calibration", "calibration"), ("validation", "held-out")):
        part = (rows.get(key) or {}).get(kind)
        if part:
            values = np.asarray(part["joint_values"], dtype=float).reshape(part["n"], -1)
            outlier = np.zeros(part["n"], dtype=bool)
            out.append(plots.RowSet(name, _quantities(kind, part), values, outlier))
    return out


def contact_noise(report: dict, kind: str) -> dict[str, list[tuple[str, float]]]:
    """The noise sigmas [mm, mrad] of a kind's distance and tilt: estimated, else stated."""
    noise = report.get("noise") or {}
    estimated, given = noise.get("estimated") or {}, noise.get("given") or {}
    out = {}
    label = "length error" if kind == "distance" else "distance"
    for what, key, stated in (
        (label, f"position:{kind}", "position"),
        ("tilt", f"orientation:{kind}", "orientation"),
    ):
        if isinstance(estimated.get(key), (int, float)):
            out[what] = [("estimated", 1e3 * float(estimated[key]))]
        elif isinstance(given.get(stated), (int, float)):
            out[what] = [("stated", 1e3 * float(given[stated]))]
    return out


def _kind_figures(report: dict, kind: str) -> list[Figure]:
    sets = kind_sets(report, kind)
    if not sets:
        return []
    rows = report["rows"]
    title = f"{kind} contacts ({KIND_TITLES.get(kind, kind)})"
    return [
        Figure(
            f"residuals-by-touch-{kind}",
            f"{title}: residual per touch, before and after",
            plots.residuals_by_row(sets),
            "Every touch of this kind, sorted by its residual after calibration, with its "
            "residual before (the nominal robot, its planes, points and tool point fitted to "
            "it). The after curve should be flat at the noise level; a few touches far above "
            "the rest are bad touches (a slipped probe, a dirty plane), a long slope means the "
            "model misses something.",
        ),
        Figure(
            f"histograms-{kind}",
            f"{title}: residuals against the noise",
            plots.residual_histograms(sets, contact_noise(report, kind)),
            "Histograms of the residual sizes after calibration, against the curve Gaussian "
            "noise of the estimated (or stated) sigma would give: a distance has one noisy "
            "component, a tilt two, a fixed point's residual three. Residuals far right of it "
            "mean an unmodelled error or outliers.",
        ),
        Figure(
            f"against-joints-{kind}",
            f"{title}: residual against each joint's value",
            plots.residuals_against_joints(rows["joints"], rows["joint_units"], sets),
            "The distance residual after calibration against each joint, with the binned "
            "median. It should be flat; a trend over a joint's range points at that joint.",
        ),
    ]


def contact_page(report: dict, view_html: str | None = None, view_png: bytes | None = None) -> str:
    """The page (HTML text) of a checked contact report (:func:`.report_file.check_report`)."""
    title = f"modcal contact calibration report: {report['model']}"
    figures = [f for kind in report["calibration"]["contacts"] for f in _kind_figures(report, kind)]
    change = origin_change_figure(report)
    if change is not None:
        figures.append(change)
    body = [
        f"<h1>{_e(title)}</h1>",
        '<section id="summary"><h2>Summary</h2>',
        contact_summary_html(report),
        contact_error_table(report),
        tracker_table(report),
        "</section>",
        '<section id="targets"><h2>Planes, points and tool point</h2>',
        targets_html(report),
        "</section>",
        *(figure_html(f) for f in figures),
        '<section id="parameters"><h2>Parameters</h2>',
        parameter_table(report),
        "<h3>Combinations the contacts cannot see (left at their nominal values; the gauges of "
        "the planes, points and tool point included)</h3>",
        list_html(report.get("unidentifiable")),
        "</section>",
        generic_sections(report),
        '<section id="view"><h2>3D view</h2>',
        view_block(view_html, view_png),
        "</section>",
    ]
    return page_html(title, body)
