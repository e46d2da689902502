"""The calibration report as one self-contained HTML page: summary, error tables, figures, the 3D
view.

Everything is inlined (figures as SVG, the meshcat view as an ``iframe`` ``srcdoc``, a PNG view as
a ``data:`` URI), so the page opens offline and fetches nothing. The figures are those of
:mod:`.plots`; figures that need per-row residuals appear when the report has its ``rows`` section
(``modcal calibrate --report`` writes it).
"""

from __future__ import annotations

import base64
import html
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..files import write_atomic
from . import plots
from .html import check_output
from .png import screenshot_page
from .report_compliance import compliance_section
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

STYLE = """
body {
  font-family: sans-serif; margin: 1.5em auto; padding: 0 1em; max-width: 1180px; color: #222;
}
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 2px 8px; text-align: left; vertical-align: top; }
table.nested th, table.nested td { border-color: #e2e2e2; }
tr.unidentifiable td { color: #888; }
figure { margin: 1em 0; } figcaption { font-size: 0.9em; color: #444; max-width: 60em; }
svg { max-width: 100%; height: auto; }
iframe.view { width: 100%; height: 640px; border: 1px solid #ccc; }
img.view { max-width: 100%; border: 1px solid #ccc; }
.warning { color: #a33; }
"""


@dataclass(frozen=True)
class Figure:
    """A figure of the page: its anchor, title, inline SVG and what to look for in it."""

    key: str
    title: str
    svg: str
    look_for: str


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


def _twist_changes(report: dict):
    """Per joint block: the length of its identified twist, translation and rotation [mm, mrad], and
    their stds (the components' combined), from the parameters."""
    joints = [b["name"] for b in report.get("blocks", []) if b.get("kind") == "joint"]
    values = {p["name"]: (p["value"], p["std"]) for p in report["parameters"]}
    out = []
    for joint in joints:
        parts = {
            axis: values.get(f"{joint}.{axis}", (0.0, 0.0))
            for axis in ("dx", "dy", "dz", "rx", "ry", "rz", "dq")
        }
        t = np.array([parts[a] for a in ("dx", "dy", "dz")])
        r = np.array([parts[a] for a in ("rx", "ry", "rz", "dq")])
        out.append(
            (
                joint,
                1e3 * np.linalg.norm(t[:, 0]),
                1e3 * np.linalg.norm(r[:, 0]),
                1e3 * np.linalg.norm(t[:, 1]),
                1e3 * np.linalg.norm(r[:, 1]),
            )
        )
    return out


def _origin_change_figure(report: dict) -> Figure | None:
    """Each joint's change: the report's ``origin_changes`` (the URDF's change, with std and
    tolerance) when it has them, else the length of each identified twist."""
    changes = report.get("origin_changes")
    keys = ("joint", "translation_m", "rotation_rad")
    if (
        isinstance(changes, list)
        and changes
        and all(isinstance(c, dict) and all(k in c for k in keys) for c in changes)
    ):
        joints = [c["joint"] for c in changes]
        column = lambda key: np.array([1e3 * float(c.get(key) or 0.0) for c in changes])  # noqa: E731
        tolerance = (
            (column("tolerance_m"), column("tolerance_rad"))
            if all("tolerance_m" in c and "tolerance_rad" in c for c in changes)
            else None
        )
        svg = plots.origin_changes(
            joints,
            column("translation_m"),
            column("rotation_rad"),
            column("translation_std_m"),
            column("rotation_std_rad"),
            tolerance,
        )
        what = (
            "The change the calibrated URDF makes to each joint origin (the report's "
            "origin_changes, largest first), translation and rotation, with 1-std error bars and "
            "the joint's tolerance as a black tick."
        )
    else:
        twists = _twist_changes(report)
        if not twists:
            return None
        joints, t, r, t_std, r_std = (list(c) for c in zip(*twists))
        svg = plots.origin_changes(
            joints, np.array(t), np.array(r), np.array(t_std), np.array(r_std)
        )
        what = (
            "The length of each joint's identified twist: translation |dx, dy, dz| and rotation "
            "|rx, ry, rz, dq|, with the standard deviations of the "
            "components combined as error bars."
        )
    return Figure(
        "origin-changes",
        "Change of each joint origin",
        svg,
        what + " Changes of a few mm / mrad are machining and assembly; a change many times its "
        "tolerance, or a large change with a large bar, is a direction the data barely see.",
    )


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
    change = _origin_change_figure(report)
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


def view_block(view_html: str | None = None, view_png: bytes | None = None) -> str:
    """The 3D view inlined: the meshcat page in an ``iframe`` (``srcdoc``), or a PNG as a ``data:``
    URI."""
    if view_html is not None:
        page = screenshot_page(view_html)  # the scene drawn before the load event, controls hidden
        srcdoc = html.escape(page, quote=True)
        return f'<iframe class="view" title="3D view" srcdoc="{srcdoc}"></iframe>'
    if view_png is not None:
        data = base64.b64encode(view_png).decode("ascii")
        return f'<img class="view" alt="3D view" src="data:image/png;base64,{data}">'
    return (
        "<p>No 3D view: give one with <code>modcal report --view VIEW.html</code> (or a PNG), or "
        "make the page with <code>modcal calibrate --html</code>.</p>"
    )


def _figure_html(figure: Figure) -> str:
    return (
        f'<figure id="{figure.key}"><h2>{html.escape(figure.title)}</h2>{figure.svg}'
        f"<figcaption>{html.escape(figure.look_for)}</figcaption></figure>"
    )


def report_page(report: dict, view_html: str | None = None, view_png: bytes | None = None) -> str:
    """The report page (HTML text) of a checked report dict (:func:`.report_file.check_report`)."""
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
        *(_figure_html(f) for f in figures(report)),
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
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta '
        f'charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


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
