"""The calibration report as one self-contained HTML page: summary, error tables, figures, the 3D
view.

Everything is inlined (figures as SVG, the meshcat view as an ``iframe`` ``srcdoc``, a PNG view as
a ``data:`` URI), so the page opens offline and fetches nothing. The figures are those of
:mod:`.plots`; figures that need per-row residuals appear when the report has its ``rows`` section
(``modcal calibrate --report`` writes it).
"""

from __future__ import annotations

import html
import logging
import os
from pathlib import Path

import numpy as np

from ..files import write_atomic
from . import plots
from .html import check_output
from .report_compliance import compliance_section
from .report_contacts import contact_page
from .report_parts import Figure, figure_html, origin_change_figure, page_html, view_block
from .report_sections import (
    error_table,
    generic_sections,
    list_html,
    observability_html,
    outlier_table,
    parameter_table,
    per_point_from_rows,
    per_point_tables,
    summary_html,
)

log = logging.getLogger(__name__)


def _row_set(name: str, rows: dict) -> plots.RowSet:
    quantities = [
        plots.Quantity(
            "position",
            "mm",
            1e3 * np.asarray(rows["position_before_m"]),
            1e3 * np.asarray(rows["position_after_m"]),
        )
    ]
    if "orientation_after_rad" in rows:
        quantities.append(
            plots.Quantity(
                "orientation",
                "mrad",
                1e3 * np.asarray(rows["orientation_before_rad"]),
                1e3 * np.asarray(rows["orientation_after_rad"]),
            )
        )
    values = np.asarray(rows["joint_values"], dtype=float).reshape(len(quantities[0].after), -1)
    outlier = np.asarray(rows.get("outlier", [False] * len(values)), dtype=bool)
    return plots.RowSet(name, tuple(quantities), values, outlier)


def row_sets(report: dict) -> list[plots.RowSet]:
    """The calibration (and held-out) rows of the report's ``rows`` section; empty without it."""
    rows = report.get("rows") or {}
    return [
        _row_set(name, rows[key])
        for key, name in (("calibration", "calibration"), ("validation", "held-out"))
        if key in rows
    ]


def noise_levels(report: dict) -> dict[str, list[tuple[str, float]]]:
    """Per-axis noise sigmas to draw against the histograms, in mm / mrad: stated (and a
    posteriori), or estimated from the residuals (the first group of each kind)."""
    options, scale = report.get("options") or {}, report.get("sigma_scale")
    estimated = (report.get("noise") or {}).get("estimated") or {}
    out: dict[str, list[tuple[str, float]]] = {}
    for label, key in (("position", "noise_m"), ("orientation", "noise_rad")):
        if options.get(key):
            sigma = 1e3 * float(options[key])
            out[label] = [("stated", sigma)]
            if scale:
                out[label].append(("a posteriori", sigma * float(scale)))
            continue
        found = [value for name, value in estimated.items() if name.split(":")[0] == label]
        if found:
            out[label] = [("estimated", 1e3 * float(found[0]))]
    return out


def _row_figures(report: dict, sets: list[plots.RowSet]) -> list[Figure]:
    rows = report["rows"]
    return [
        Figure(
            "residuals-by-row",
            "Residual per row, before and after",
            plots.residuals_by_row(sets),
            "Every measured row, sorted by its residual after calibration. The blue curve should "
            "sit well below the orange one, and flat at the noise level. Rows ringed in red are "
            "the flagged outliers; their numbers are the 0-based data rows of the report's "
            "outliers. A few rows far above the rest are bad measurements; a long slope "
            "means the model misses something.",
        ),
        Figure(
            "histograms",
            "Residuals against the noise",
            plots.residual_histograms(sets, noise_levels(report)),
            "Histograms of the residual lengths after calibration, with the curve Gaussian noise "
            "of the stated (and the a posteriori) sigma would give. A fit at the noise level "
            "matches the curve; residuals far right of it mean an unmodelled error, a "
            "wrong noise figure or outliers.",
        ),
        Figure(
            "against-joints",
            "Residual against each joint's value",
            plots.residuals_against_joints(
                rows["joints"], rows.get("joint_units", ["rad"] * len(rows["joints"])), sets
            ),
            "The position residual after calibration against each joint, with the binned median. "
            "It should be flat. A trend or a wave over a joint's range points at that joint: "
            "compliance (sag under gravity), encoder eccentricity, or a "
            "joint model that misses a term.",
        ),
    ]


def figures(report: dict) -> list[Figure]:
    """The page's figures: those of the rows (when present), origin changes and singular values."""
    sets = row_sets(report)
    out = _row_figures(report, sets) if sets else []
    change = origin_change_figure(report)
    if change is not None:
        out.append(change)
    if report.get("singular_values"):
        out.append(
            Figure(
                "singular-values",
                "Singular values",
                plots.singular_value_plot(
                    np.asarray(report["singular_values"], float), report.get("n_identifiable")
                ),
                "The singular values of the noise-weighted identification problem, largest first. "
                "A steep drop before the last identified value means weakly observed directions: "
                "their parameters have large standard deviations. The observability indices above "
                "summarise the same spectrum.",
            )
        )
    return out


def report_page(report: dict, view_html: str | None = None, view_png: bytes | None = None) -> str:
    """The report page (HTML text) of a checked report dict (:func:`.report_file.check_report`);
    a contact calibration's is :func:`.report_contacts.contact_page`."""
    if report["measure"] == "contacts":
        return contact_page(report, view_html, view_png)
    title = f"modcal calibration report: {report['model']}"
    warnings = report.get("warnings") or []
    body = [
        f"<h1>{html.escape(title)}</h1>",
        '<section id="summary"><h2>Summary</h2>',
        summary_html(report),
        error_table(report),
        per_point_from_rows(report),
        per_point_tables(report),
        "</section>",
        '<section id="warnings"><h2>Warnings</h2>',
        f'<div class="warning">{list_html(warnings)}</div>' if warnings else "<p>none</p>",
        "<h3>Outliers (0-based data rows)</h3>",
        outlier_table(report),
        "</section>",
        *(figure_html(f) for f in figures(report)),
        '<section id="parameters"><h2>Parameters</h2>',
        parameter_table(report),
        "<h3>Combinations the data cannot see (left at their nominal values)</h3>",
        list_html(report.get("unidentifiable")),
        "<h3>Observability</h3>",
        observability_html(report),
        "</section>",
        compliance_section(report),
        generic_sections(report),
        '<section id="view"><h2>3D view</h2>',
        view_block(view_html, view_png),
        "</section>",
    ]
    return page_html(title, body)


def write_report_page(
    path: str | os.PathLike,
    report: dict,
    view_html: str | None = None,
    view_png: bytes | None = None,
) -> tuple[Path, int]:
    """Write the page atomically; the path written and the number of figures on it."""
    path = check_output(path)
    text = report_page(report, view_html, view_png)
    write_atomic(path, text)
    log.info("wrote %s (%.2f MB)", path, len(text.encode("utf-8")) / 1e6)
    return path, text.count("<figure id=")
