"""Pieces the report pages share (a tracker calibration's and a contact calibration's): the style,
figures and their HTML, each joint origin's change, the 3D view inlined, the page around a body."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass

import numpy as np

from . import plots
from .png import screenshot_page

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


def origin_change_figure(report: dict) -> Figure | None:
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


def figure_html(figure: Figure) -> str:
    return (
        f'<figure id="{figure.key}"><h2>{html.escape(figure.title)}</h2>{figure.svg}'
        f"<figcaption>{html.escape(figure.look_for)}</figcaption></figure>"
    )


def page_html(title: str, body: list[str]) -> str:
    """A self-contained page: ``title``, the shared style and the ``body`` parts in order."""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta '
        f'charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )
