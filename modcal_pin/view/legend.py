"""The legend written into the view's picture: what each colour is, the factors, the scale and the
RMS.

It is an HTML box laid over meshcat's canvas in the static page, so the HTML file and the PNG taken
of it both carry it (the live server's page does not).
"""

from __future__ import annotations

import html

from .geometry import DEFAULT_RGBA
from .marks import (
    HIGHLIGHT_RGB,
    MEASURED_RGB,
    PREDICTED_RGB,
    RESIDUAL_RGB,
    RESIDUAL_STEP,
    SCALE_RGB,
    css,
)
from .options import ViewInfo, ViewOptions
from .stand_ins import STAND_IN_RGBA

BOX_STYLE = (
    "position:fixed;left:10px;top:10px;z-index:10;background:rgba(255,255,255,0.93);"
    "border:1px solid #777;padding:7px 10px;font:12px/1.4 sans-serif;color:#111;max-width:46em"
)


def _swatch(rgb, bar: bool = False) -> str:
    size = (
        "width:22px;height:5px;vertical-align:3px"
        if bar
        else "width:12px;height:12px;vertical-align:-1px"
    )
    return (
        f'<span style="display:inline-block;{size};background:{css(rgb)};border:1px solid #333;'
        f'margin-right:5px"></span>'
    )


def _mm(value_m: float, digits: int = 4) -> str:
    return f"{value_m * 1e3:.{digits}f} mm"


def _configuration(info: ViewInfo) -> str:
    if info.configuration_source == "data row":
        return f"data row {info.pose_row}"
    return {
        "data": "the data row closest to the median",
        "given": "the configuration given",
        "zero": "the zero configuration",
    }.get(info.configuration_source, info.configuration_source)


def _residual_line(info: ViewInfo) -> str:
    bound = info.residual_bound_m or 0.0
    counts = list(info.residual_counts) + [0] * (3 - len(info.residual_counts))
    basis = (
        "99 % of pure noise" if info.residual_bound_basis == "noise" else "the RMS of the residuals"
    )
    return (
        f"residuals, magnified x{info.magnification:g}: {_swatch(RESIDUAL_RGB[0])}&le; "
        f"{_mm(bound, 3)} ({counts[0]}) {_swatch(RESIDUAL_RGB[1])}&le; "
        f"{_mm(RESIDUAL_STEP * bound, 3)} ({counts[1]}) {_swatch(RESIDUAL_RGB[2])}longer "
        f"({counts[2]}); {_mm(bound, 3)} is {html.escape(basis)}"
    )


def deflection_text(value: float, unit: str) -> str:
    """A joint deflection [rad or m] in mrad or mm."""
    return f"{value * 1e3:+.4f} {'mm' if unit == 'm' else 'mrad'}"


def sag_line(info: ViewInfo) -> str:
    """The ghost's sag under gravity at the configuration drawn (text): the factor and each
    compliant joint's deflection, true scale."""
    joints = ", ".join(f"{d.joint} {deflection_text(d.value, d.unit)}" for d in info.deflection)
    return (
        f"sag under gravity x{info.exaggeration:g} (the calibrated robot bends by its "
        f"compliances; true deflection here: {joints})"
    )


def legend_lines(robot: str, info: ViewInfo, options: ViewOptions) -> list[str]:
    """The legend's lines (HTML) for what a view drew."""
    lines = [
        f"<b>{html.escape(robot)}</b> at {html.escape(_configuration(info))}",
        f"{_swatch(DEFAULT_RGBA)}nominal robot (its URDF colours)",
    ]
    if info.stand_ins:
        lines.append(
            f"{_swatch(STAND_IN_RGBA)}links whose meshes were not found: cylinders between joint "
            "frames and collision shapes"
        )
    if info.ghost:
        lines.append(
            f"{_swatch(options.ghost_color)}calibrated robot, its changes exaggerated "
            f"x{info.exaggeration:g}"
        )
    if info.deflection:
        lines.append(html.escape(sag_line(info)))
    if info.n_points:
        lines += [
            f"{_swatch(MEASURED_RGB)}measured points ({info.n_points})",
            f"{_swatch(PREDICTED_RGB)}predicted by the "
            f"{'calibrated' if info.ghost else 'nominal'} robot",
            _residual_line(info),
        ]
        if info.pose_row is not None and info.pose_residual_m is not None:
            lines.append(
                f"{_swatch(HIGHLIGHT_RGB)}row {info.pose_row}: residual {_mm(info.pose_residual_m)}"
            )
        if info.rms_nominal_m is not None:
            rms = f"nominal {_mm(info.rms_nominal_m)}"
            if info.rms_calibrated_m is not None:
                rms += f" &rarr; calibrated {_mm(info.rms_calibrated_m)}"
            seen = " (through the registration given)" if options.registration is not None else ""
            lines.append(f"RMS residual of the points drawn{seen}: {rms}")
    if info.scale_m:
        lines.append(
            f"{_swatch(SCALE_RGB, bar=True)}scale bar (on the floor) and grid squares: "
            f"{info.scale_m * 1e3:g} mm"
        )
    lines += [html.escape(line) for line in options.caption]
    return lines


def with_legend(page: str, robot: str, info: ViewInfo, options: ViewOptions) -> str:
    """meshcat's static page with the legend box laid over its canvas (unchanged without
    ``options.legend``)."""
    if not options.legend:
        return page
    box = (
        f'<div id="modcal-legend" style="{BOX_STYLE}">'
        + "<br>".join(legend_lines(robot, info, options))
        + "</div>"
    )
    head, tail = page.rsplit("</body>", 1)
    return head + box + "</body>" + tail
