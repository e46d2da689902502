"""The report page's figures, drawn by matplotlib (Agg, imported when first needed) as inline SVG.

Lengths are plotted in mm and angles in mrad. The colours are the Okabe-Ito palette, which
readers with the common colour-vision deficiencies can still tell apart. Above
:data:`RASTER_ABOVE` points, a scatter is embedded as an image inside the SVG, so that 10,000
rows stay a small file that draws fast. Text stays text (``svg.fonttype`` "none"), so a browser
can search it.
"""

from __future__ import annotations

import io
import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

BEFORE, AFTER, HELD_OUT, OUTLIER, NOISE, GREY = (
    "#E69F00",
    "#0072B2",
    "#009E73",
    "#D55E00",
    "#000000",
    "#999999",
)
RASTER_ABOVE = 500
MAX_LABELLED_OUTLIERS = 12
_PROLOG = re.compile(r"^.*?(?=<svg)", re.S)


@dataclass(frozen=True)
class Quantity:
    """One residual kind of a set of rows: ``label`` ("position"), ``unit`` ("mm"), the residual's
    length per row before (None: not known) and after, and ``dof``, the number of noisy
    components each length is made of (3 for a point, 1 for a distance)."""

    label: str
    unit: str
    before: np.ndarray | None
    after: np.ndarray
    dof: int = 3


@dataclass(frozen=True)
class RowSet:
    """Rows of one data set ("calibration", "held-out"): residual quantities, joint values (N, J),
    outlier flags."""

    name: str
    quantities: tuple[Quantity, ...]
    joint_values: np.ndarray
    outlier: np.ndarray


def _pyplot():
    import matplotlib  # lazily: the rest of modcal does not need it

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "svg.fonttype": "none",
            "font.size": 9,
            "axes.grid": True,
            "grid.alpha": 0.3,
            "svg.hashsalt": "modcal",
        }
    )
    return plt


def svg_text(figure: Figure) -> str:
    """The figure as an ``<svg>`` element for inlining in HTML (no XML prolog or DOCTYPE); closes
    it."""
    plt = _pyplot()
    buffer = io.StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(figure)
    return _PROLOG.sub("", buffer.getvalue(), count=1)


@dataclass(frozen=True)
class Margins:
    """A figure's margins and the gaps between its axes [inches]."""

    left: float = 0.75
    right: float = 0.15
    bottom: float = 0.5
    top: float = 0.3
    between_x: float = 0.75
    between_y: float = 0.75


def _margins(figure, rows: int, columns: int, margins: Margins | None = None) -> None:
    """Fixed margins and gaps (cheaper than ``tight_layout``, which draws the figure twice)."""
    m = Margins() if margins is None else margins
    width, height = figure.get_size_inches()
    axis_w = (width - m.left - m.right - (columns - 1) * m.between_x) / columns
    axis_h = (height - m.bottom - m.top - (rows - 1) * m.between_y) / rows
    figure.subplots_adjust(
        left=m.left / width,
        right=1 - m.right / width,
        bottom=m.bottom / height,
        top=1 - m.top / height,
        wspace=m.between_x / axis_w,
        hspace=m.between_y / axis_h,
    )


def _raster(n: int) -> bool:
    return n > RASTER_ABOVE


def _ring_outliers(ax, x: np.ndarray, after: np.ndarray, order: np.ndarray, flagged) -> None:
    """The flagged rows (positions ``flagged`` in the sorted ``after``) ringed and labelled with
    their row numbers ``order[k]``, staggered so that neighbours stay legible."""
    if not flagged.size:
        return
    ax.scatter(
        x[flagged],
        after[flagged],
        s=40,
        facecolors="none",
        edgecolors=OUTLIER,
        linewidths=1.2,
        label="flagged outlier",
    )
    for n, k in enumerate(flagged[:MAX_LABELLED_OUTLIERS]):
        ax.annotate(
            str(order[k]),
            (x[k], after[k]),
            textcoords="offset points",
            xytext=(6 + 14 * (n % 4), -12 - 9 * (n % 4)),
            fontsize=7,
            color=OUTLIER,
            arrowprops={"arrowstyle": "-", "color": OUTLIER, "linewidth": 0.5},
        )


def residuals_by_row(sets: list[RowSet]) -> str:
    """Each row's residual before and after, rows sorted by the residual after; flagged outliers
    ringed and labelled with their row numbers (0-based data rows)."""
    plt = _pyplot()
    n_q = max(len(s.quantities) for s in sets)
    figure, axes = plt.subplots(len(sets), n_q, figsize=(5.2 * n_q, 2.9 * len(sets)), squeeze=False)
    for i, rows in enumerate(sets):
        for j, q in enumerate(rows.quantities):
            ax = axes[i][j]
            order = np.argsort(-q.after, kind="stable")
            x = np.arange(len(order))
            raster = _raster(len(order))
            if q.before is not None:
                ax.scatter(
                    x,
                    q.before[order],
                    s=6,
                    color=BEFORE,
                    label="before (nominal)",
                    rasterized=raster,
                )
            ax.scatter(
                x, q.after[order], s=6, color=AFTER, label="after (calibrated)", rasterized=raster
            )
            _ring_outliers(ax, x, q.after[order], order, np.flatnonzero(rows.outlier[order]))
            before = q.after if q.before is None else q.before
            if before.min(initial=1.0) > 0 and q.after.min(initial=1.0) > 0:
                ax.set_yscale("log")
                ax.yaxis.set_minor_formatter(
                    plt.NullFormatter()
                )  # decades labelled, the rest only ticked
            ax.set_title(f"{rows.name}: {q.label} residual per row")
            ax.set_xlabel("rows, sorted by the residual after calibration")
            ax.set_ylabel(f"{q.label} residual [{q.unit}]")
            ax.legend(fontsize=7, loc="upper right")
        for j in range(len(rows.quantities), n_q):
            axes[i][j].set_visible(False)
    _margins(figure, len(sets), n_q, Margins(between_y=0.8))
    return svg_text(figure)


def chi_density(r: np.ndarray, sigma: float, dof: int = 3) -> np.ndarray:
    """Density of the length of a ``dof``-D vector of independent N(0, sigma^2) components: the
    chi law (3: Maxwell, 2: Rayleigh, 1: half-normal)."""
    scale = 2 ** (dof / 2 - 1) * math.gamma(dof / 2) * sigma**dof
    return r ** (dof - 1) * np.exp(-(r**2) / (2 * sigma**2)) / scale


def residual_histograms(sets: list[RowSet], noise: dict[str, list[tuple[str, float]]]) -> str:
    """Histograms of the residuals after calibration (each data set), against the density of
    residual lengths that Gaussian noise of each sigma in ``noise`` (quantity label -> [(what, sigma
    per axis in the quantity's plot unit)]) would give: a fit at the noise level matches the curve,
    a long tail means unmodelled errors or outliers."""
    plt = _pyplot()
    labels = list(dict.fromkeys(q.label for s in sets for q in s.quantities))
    figure, axes = plt.subplots(1, len(labels), figsize=(5.2 * len(labels), 3.1), squeeze=False)
    for ax, label in zip(axes[0], labels):
        unit, dof = "", 3
        top = 0.0
        for rows, colour in zip(sets, (AFTER, HELD_OUT)):
            for q in rows.quantities:
                if q.label == label:
                    unit, dof = q.unit, q.dof
                    top = max(top, float(np.max(q.after, initial=0.0)))
                    ax.hist(
                        q.after,
                        bins=min(60, max(8, len(q.after) // 8)),
                        density=True,
                        alpha=0.55,
                        color=colour,
                        label=f"{rows.name} (after)",
                    )
        r = np.linspace(0.0, max(top, 1e-12) * 1.05, 400)
        for (what, sigma), style in zip(noise.get(label, []), ("-", "--", ":")):
            ax.plot(
                r,
                chi_density(r, sigma, dof),
                style,
                color=NOISE,
                linewidth=1.2,
                label=f"noise {what}: {sigma:.4g} {unit} per axis",
            )
        ax.set_title(f"{label} residual after calibration")
        ax.set_xlabel(f"{label} residual [{unit}]")
        ax.set_ylabel("density")
        ax.legend(fontsize=7)
    _margins(figure, 1, len(labels))
    return svg_text(figure)


def _binned_median(x: np.ndarray, y: np.ndarray, bins: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """The median of ``y`` in equal-width bins of ``x`` (bins with fewer than 3 rows left out)."""
    if x.size < 6 or np.ptp(x) <= 0:
        return np.zeros(0), np.zeros(0)
    edges = np.linspace(x.min(), x.max(), bins + 1)
    which = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
    keep = [b for b in range(bins) if np.sum(which == b) >= 3]
    return (
        np.array([(edges[b] + edges[b + 1]) / 2 for b in keep]),
        np.array([np.median(y[which == b]) for b in keep]),
    )


def residuals_against_joints(joints: list[str], units: list[str], sets: list[RowSet]) -> str:
    """The position residual after calibration against each joint's value, one panel per joint, with
    the binned median: a trend or a wave over a joint's range is what compliance, encoder
    eccentricity or a wrong joint model leave behind."""
    plt = _pyplot()
    columns = min(4, len(joints))
    lines = math.ceil(len(joints) / columns)
    figure, axes = plt.subplots(lines, columns, figsize=(3.3 * columns, 2.6 * lines), squeeze=False)
    for k, (joint, unit) in enumerate(zip(joints, units)):
        ax = axes[k // columns][k % columns]
        for rows, colour in zip(sets, (AFTER, HELD_OUT)):
            q = rows.quantities[0]
            x = rows.joint_values[:, k]
            ax.scatter(
                x,
                q.after,
                s=5,
                color=colour,
                alpha=0.6,
                label=rows.name,
                rasterized=_raster(len(x)),
            )
            mx, my = _binned_median(x, q.after)
            ax.plot(mx, my, color=colour, linewidth=1.5)
        ax.set_title(joint, fontsize=8)
        ax.set_xlabel(f"joint value [{unit}]")
        ax.set_ylabel(f"{sets[0].quantities[0].label} [{sets[0].quantities[0].unit}]")
        if k == 0:
            ax.legend(fontsize=7)
    for k in range(len(joints), lines * columns):
        axes[k // columns][k % columns].set_visible(False)
    _margins(figure, lines, columns, Margins(left=0.6, between_x=0.65, between_y=0.75))
    return svg_text(figure)


def origin_changes(
    joints: list[str],
    translation_mm: np.ndarray,
    rotation_mrad: np.ndarray,
    translation_std_mm: np.ndarray | None = None,
    rotation_std_mrad: np.ndarray | None = None,
    tolerance: tuple[np.ndarray, np.ndarray] | None = None,
) -> str:
    """Bars of each joint's change: translation [mm] and rotation [mrad], with 1-std error bars and,
    when given, each joint's tolerance (mm, mrad) as a black tick."""
    plt = _pyplot()
    figure, axes = plt.subplots(
        1, 2, figsize=(10.4, 0.9 + 0.28 * max(len(joints), 4)), squeeze=False
    )
    y = np.arange(len(joints))
    sides = (
        (axes[0][0], translation_mm, translation_std_mm, AFTER, "translation [mm]", 0),
        (axes[0][1], rotation_mrad, rotation_std_mrad, BEFORE, "rotation [mrad]", 1),
    )
    for ax, values, std, colour, what, k in sides:
        ax.barh(y, values, xerr=std, color=colour, ecolor=GREY, capsize=2)
        if tolerance is not None:
            ax.plot(
                tolerance[k],
                y,
                "|",
                color=NOISE,
                markersize=12,
                markeredgewidth=2,
                label="tolerance" if k == 0 else None,
            )
        ax.set_yticks(y, joints, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel(f"change of the joint origin, {what}")
    if tolerance is not None:
        axes[0][0].legend(fontsize=7, loc="lower right")
    axes[0][1].set_yticklabels([])
    _margins(figure, 1, 2, Margins(left=1.5, between_x=0.3))
    return svg_text(figure)


def singular_value_plot(values: np.ndarray, rank: int | None) -> str:
    """The singular values of the noise-weighted regressor on a log scale, the identified ones
    filled."""
    plt = _pyplot()
    figure, ax = plt.subplots(figsize=(5.6, 3.0))
    k = np.arange(1, len(values) + 1)
    shown = np.where(values > 0, values, np.nan)
    ax.semilogy(k, shown, "-", color=GREY, linewidth=0.8)
    cut = len(values) if rank is None else rank
    ax.semilogy(k[:cut], shown[:cut], "o", color=AFTER, markersize=4, label="identified directions")
    if cut < len(values):
        ax.semilogy(
            k[cut:],
            shown[cut:],
            "o",
            color=OUTLIER,
            markerfacecolor="none",
            markersize=4,
            label="left at nominal",
        )
    ax.set_xlabel("singular value index")
    ax.set_ylabel("singular value (weighted)")
    ax.set_title("singular values of the identification")
    ax.legend(fontsize=7)
    _margins(figure, 1, 1)
    return svg_text(figure)
