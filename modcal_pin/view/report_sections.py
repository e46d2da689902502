"""The report page's text: summary, error tables, parameter table, and any other report section, as
HTML.

Error figures are written as the command line prints them (``f"{m * 1e3:.4f} mm"``,
``f"{rad * 1e3:.4f} mrad"``), so the page and the terminal can be compared digit for digit. Sections
the page has no special layout for (a ``prior``, the estimated ``noise``, ``origin_changes``) are
shown as nested tables, lengths in mm and angles in mrad by their key's unit suffix.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Sequence

GENERIC_SECTIONS = (
    ("prior", "Prior (tolerances)"),
    ("noise", "Noise"),
    ("origin_changes", "Origin changes"),
)
MAX_LIST_ITEMS = 200


def millimetres(value_m: float) -> str:
    return f"{value_m * 1e3:.4f} mm"


def milliradians(value_rad: float) -> str:
    return f"{value_rad * 1e3:.4f} mrad"


def _e(value) -> str:
    return html.escape(str(value), quote=True)


def _number(key: str, value: float) -> str:
    """A number by its key's unit suffix: ``_m`` in mm, ``_rad`` in mrad, else 6 significant
    digits."""
    if not math.isfinite(value):
        return str(value)
    if key.endswith("_m"):
        return millimetres(value)
    if key.endswith("_rad"):
        return milliradians(value)
    return f"{value:.6g}"


def value_html(key: str, value: object, depth: int = 0) -> str:
    """Any JSON value as HTML: scalars as text, objects and lists of objects as nested tables."""
    if isinstance(value, bool) or value is None:
        return _e(value)
    if isinstance(value, (int, float)):
        return _e(
            _number(key, float(value))
            if isinstance(value, float) or key.endswith(("_m", "_rad"))
            else value
        )
    if isinstance(value, str):
        return _e(value)
    if isinstance(value, dict):
        if depth > 4:
            return _e("{...}")
        rows = "".join(
            f"<tr><th>{_e(k)}</th><td>{value_html(str(k), v, depth + 1)}</td></tr>"
            for k, v in value.items()
        )
        return f'<table class="nested">{rows}</table>'
    if isinstance(value, list):
        shown = value[:MAX_LIST_ITEMS]
        more = f" ... ({len(value) - len(shown)} more)" if len(value) > len(shown) else ""
        if all(not isinstance(v, (dict, list)) for v in shown):
            return ", ".join(value_html(key, v, depth + 1) for v in shown) + _e(more)
        return "".join(f"<div>{value_html(key, v, depth + 1)}</div>" for v in shown) + _e(more)
    return _e(value)


def _stats_cells(stats: dict | None) -> str:
    if not stats:
        return "<td></td>" * 5
    cells = [str(stats.get("n", ""))]
    for key, unit in (
        ("rms_position_m", millimetres),
        ("max_position_m", millimetres),
        ("rms_orientation_rad", milliradians),
        ("max_orientation_rad", milliradians),
    ):
        value = stats.get(key)
        cells.append("" if value is None else unit(value))
    return "".join(f"<td>{_e(c)}</td>" for c in cells)


def stats_table(sections: dict[str, dict | None], css: str = "errors") -> str:
    """RMS and max errors before and after of ``sections`` ({"calibration" | "validation":
    {before, after}}, either absent or None), one row per stage present."""
    head = (
        "<tr><th>data</th><th>robot</th><th>rows</th><th>RMS position</th><th>max position</th>"
        "<th>RMS orientation</th><th>max orientation</th></tr>"
    )
    rows = []
    stages = (("before", "nominal, registered"), ("after", "calibrated"))
    for section, what in (("calibration", "calibration"), ("validation", "held-out")):
        for stage, robot in stages:
            stats = (sections.get(section) or {}).get(stage)
            if stats is not None:
                rows.append(
                    f'<tr class="{section}-{stage}"><td>{what}</td><td>{robot}</td>'
                    f"{_stats_cells(stats)}</tr>"
                )
    return f'<table class="{css}">{head}{"".join(rows)}</table>'


def error_table(report: dict) -> str:
    """RMS and max errors before and after, on the calibration rows and (when present) held out."""
    return stats_table({s: report.get(s) for s in ("calibration", "validation")})


def _per_point_table(value: dict) -> str | None:
    """``{point: {before: stats, after: stats}}`` as one table (None for another shape)."""
    if not all(
        isinstance(v, dict)
        and isinstance(v.get("before"), dict)
        and isinstance(v.get("after"), dict)
        for v in value.values()
    ):
        return None
    columns: list[tuple[str, str, Callable[[float], str]]] = [
        ("rms_position_m", "RMS position", millimetres),
        ("max_position_m", "max position", millimetres),
    ]
    if any(v["after"].get("rms_orientation_rad") is not None for v in value.values()):
        columns.append(("rms_orientation_rad", "RMS orientation", milliradians))
    head = (
        "<tr><th>point</th><th>rows</th>"
        + "".join(f"<th>{title} before</th><th>{title} after</th>" for _, title, _ in columns)
        + "</tr>"
    )
    body = []
    for point, stages in value.items():
        b, a = stages["before"], stages["after"]
        cells = [point, a.get("n", "")]
        for key, _, unit in columns:
            cells += [unit(x[key]) if x.get(key) is not None else "" for x in (b, a)]
        body.append("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in cells) + "</tr>")
    return f'<table class="per-point">{head}{"".join(body)}</table>'


def has_per_point_sections(report: dict) -> bool:
    return any(
        (report.get(s) or {}).get(k)
        for s in ("calibration", "validation")
        for k in ("per_marker", "per_frame")
    )


def per_point_tables(report: dict) -> str:
    """The per-marker and per-frame figures of the calibration and validation sections, when
    present."""
    parts = []
    for section in ("calibration", "validation"):
        for key in ("per_marker", "per_frame"):
            value = (report.get(section) or {}).get(key)
            if value and isinstance(value, dict):
                table = _per_point_table(value) or value_html(key, value)
                what = "held-out" if section == "validation" else section
                parts.append(
                    f"<h3>{_e(what)}: {_e(key.replace('_', ' '))} "
                    f"({_e(section)}.{_e(key)})</h3>{table}"
                )
    return "".join(parts)


def _noise_text(report: dict) -> str:
    options = report.get("options") or {}
    given = []
    if options.get("noise_m") is not None:
        given.append(f"{millimetres(options['noise_m'])} per axis")
    if options.get("noise_rad") is not None and report.get("measure") == "pose":
        given.append(f"{milliradians(options['noise_rad'])} per axis")
    parts = ["stated: " + ", ".join(given)] if given else []
    if given and report.get("sigma_scale") is not None:
        parts.append(f"residuals / stated noise (a posteriori scale): {report['sigma_scale']:.4g}")
    estimated = (
        (report.get("noise") or {}).get("estimated")
        if isinstance(report.get("noise"), dict)
        else None
    )
    if isinstance(estimated, dict) and estimated:
        parts.append(
            "estimated from the residuals, per axis: "
            + ", ".join(
                f"{name} {milliradians(v) if name.startswith('orientation') else millimetres(v)}"
                for name, v in estimated.items()
                if isinstance(v, (int, float))
            )
        )
    elif "noise" in report:
        parts.append("see Noise below")
    return "; ".join(parts)


def summary_html(report: dict) -> str:
    """The key facts: robot, data, rows, measure, identifiable count, noise, convergence."""
    rows_section = report.get("rows") or {}
    counts = [
        f"{(report.get(s) or {}).get('after', {}).get('n', '?')} {what}"
        for s, what in (("calibration", "calibration"), ("validation", "held-out"))
        if s in report
    ]
    files = report.get("data_files") or {}
    alone = sum(1 for p in report["parameters"] if p.get("identifiable"))
    facts = [
        ("robot", f"{report['model']} ({report.get('source', '')})"),
        ("measured frames", ", ".join(report.get("frames", []))),
        ("data files", ", ".join(f"{k}: {v}" for k, v in files.items() if v) or "not recorded"),
        (
            "rows",
            ", ".join(counts)
            + (f"; joints {', '.join(rows_section['joints'])}" if rows_section else ""),
        ),
        ("measure", f"{report['measure']}, {report.get('error_model', '')}"),
        (
            "identifiable",
            f"{report['n_identifiable']} directions identified (registration included), "
            f"{alone} of the {report['n_parameters']} robot error parameters identifiable alone; "
            f"{report.get('n_equations', '?')} equations",
        ),
        ("noise", _noise_text(report)),
        *run_facts(report),
    ]
    return facts_table(facts)


def run_facts(report: dict) -> list[tuple[str, str]]:
    """The summary's rows on the run: the solver's iterations and stop, modcal's version."""
    return [
        (
            "solver",
            f"{report['iterations']} iterations, "
            f"{'converged' if report['converged'] else 'NOT converged'} "
            f"({report.get('stop_reason', '')}), {report.get('time_s', float('nan')):.3f} s",
        ),
        (
            "modcal",
            f"{report.get('modcal_version', '?')}, report_version "
            f"{report.get('report_version', '?')}",
        ),
    ]


def facts_table(facts: list[tuple[str, str]]) -> str:
    """(name, text) rows as the page's summary table."""
    body = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in facts)
    return f'<table class="summary">{body}</table>'


def _scaled(value: float, unit: str) -> str:
    return (
        f"{value * 1e3:.4f} {'mm' if unit == 'm' else 'mrad'}"
        if unit in ("m", "rad")
        else f"{value:.6g}"
    )


def parameter_table(report: dict) -> str:
    """Value, standard deviation, tolerance (the joint's, from the report's ``origin_changes``, when
    it has them) and identifiability of each parameter."""
    per_joint = {
        c["joint"]: c
        for c in report.get("origin_changes") or []
        if isinstance(c, dict) and "joint" in c
    }
    rows = []
    for p in report["parameters"]:
        unit = p.get("unit", "")
        joint = per_joint.get(p["name"].rsplit(".", 1)[0], {})
        tolerance = p.get("tolerance", joint.get("tolerance_m" if unit == "m" else "tolerance_rad"))
        cells = [
            p["name"],
            _scaled(p["value"], unit),
            _scaled(p["std"], unit),
            "" if not isinstance(tolerance, (int, float)) else _scaled(tolerance, unit),
            "yes" if p.get("identifiable") else "no",
        ]
        css = "" if p.get("identifiable") else ' class="unidentifiable"'
        rows.append(f"<tr{css}>" + "".join(f"<td>{_e(c)}</td>" for c in cells) + "</tr>")
    head = (
        "<tr><th>parameter</th><th>value</th><th>std</th><th>tolerance</th>"
        "<th>identifiable alone</th></tr>"
    )
    return f'<table class="parameters">{head}{"".join(rows)}</table>'


def observability_html(report: dict) -> str:
    indices = report.get("observability") or {}
    return value_html("observability", indices) if indices else ""


def list_html(items: Sequence[object] | None) -> str:
    if not items:
        return "<p>none</p>"
    return "<ul>" + "".join(f"<li>{value_html('', item)}</li>" for item in items) + "</ul>"


def generic_sections(report: dict) -> str:
    """The report's ``prior``, ``noise`` and ``origin_changes`` sections, when present, as nested
    tables."""
    return "".join(
        f'<section id="{key}"><h2>{_e(title)}</h2>{value_html(key, report[key])}</section>'
        for key, title in GENERIC_SECTIONS
        if key in report
    )


def outlier_table(report: dict) -> str:
    """The flagged rows: 0-based data row, measured point, position and orientation error, robust
    score."""
    outliers = report.get("outliers") or []
    if not outliers:
        return "<p>none</p>"
    head = (
        "<tr><th>row</th><th>point</th><th>position</th><th>orientation</th>"
        "<th>score (robust std)</th></tr>"
    )
    rows = "".join(
        "<tr>"
        + "".join(
            f"<td>{_e(c)}</td>"
            for c in (
                o.get("row", ""),
                o.get("point", ""),
                millimetres(o["position_m"]) if "position_m" in o else "",
                milliradians(o["orientation_rad"]) if o.get("orientation_rad") is not None else "",
                f"{o['score']:.3g}" if "score" in o else "",
            )
        )
        + "</tr>"
        for o in outliers
    )
    return f'<table class="outliers">{head}{rows}</table>'


def _rms(values) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else float("nan")


def per_point_from_rows(report: dict) -> str:
    """RMS position error per measured point (marker or frame), before and after, from the ``rows``
    section; empty when the rows hold a single point or the report has its own per-point
    sections."""
    rows = report.get("rows") or {}
    parts = {key: rows[key] for key in ("calibration", "validation") if key in rows}
    points = sorted({p for part in parts.values() for p in part["point"]})
    if len(points) < 2 or has_per_point_sections(report):  # the report's own figures come first
        return ""
    head = (
        "<tr><th>data</th><th>point</th><th>rows</th><th>RMS position before</th>"
        "<th>RMS position after</th></tr>"
    )
    body = []
    for key, part in parts.items():
        for point in points:
            picked = [k for k, p in enumerate(part["point"]) if p == point]
            before = _rms([part["position_before_m"][k] for k in picked])
            after = _rms([part["position_after_m"][k] for k in picked])
            body.append(
                f"<tr><td>{_e('held-out' if key == 'validation' else key)}</td><td>{_e(point)}</td>"
                f"<td>{len(picked)}</td><td>{_e(millimetres(before))}</td><td>{_e(millimetres(after))}</td></tr>"
            )
    return (
        "<h3>Per measured point (from the rows)</h3>"
        f'<table class="per-point">{head}{"".join(body)}</table>'
    )
