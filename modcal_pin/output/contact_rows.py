"""Per-touch residuals of a contact calibration, before and after, for its report's ``rows``
section.

Each touch is scored by :func:`~modcal_pin.engine.contact_fit.touch_residuals`: after, the
calibrated robot, its tool points and the planes and points the calibration estimated (the fit's
own residuals on its rows; the same model on held-out rows); before, the nominal robot with the
planes, points and tool points fitted to it. Per kind: ``distance_m``, the signed distance from the
plane (``plane``, ``flush``) or the error of a ballbar length (``distance``, one value a pair, at
its first row); ``tilt_rad``, the angle between a flush row's tool axis and the plane's normal;
``point_m``, the distance from a fixed point; each also as ``distance_before_m``,
``tilt_before_rad``, ``point_before_m``. Joint values are the readings (rad or m).
"""

from __future__ import annotations

import numpy as np

from ..engine.contact_fit import ContactResult, touch_residuals
from ..measurements.contacts import ContactSet
from ..measurements.joint_values import data_values
from .residual_rows import json_floats


def _lengths(kind: str, r: np.ndarray, when: str) -> dict:
    """A kind's residual lengths of the rows ``r`` (n, 3); ``when``: "" (after) or "_before"."""
    if kind == "point":
        return {f"point{when}_m": json_floats(np.linalg.norm(r, axis=1))}
    out = {f"distance{when}_m": json_floats(r[:, 0])}
    if kind == "flush":
        out[f"tilt{when}_rad"] = json_floats(np.linalg.norm(r[:, 1:], axis=1))
    return out


def _kind_rows(kind: str, residuals: tuple, contacts: ContactSet, values: np.ndarray) -> dict:
    """``residuals``: the rows' components (N, 3) before and after."""
    rows = contacts.rows_of(kind)
    if kind == "distance":
        rows = rows[::2]  # a pair's residual is on its first row
    before, after = residuals
    return {
        "n": len(rows),
        "target": [contacts.targets[i] for i in rows],
        "joint_values": [json_floats(v) for v in values[rows]],
        **_lengths(kind, after[rows], ""),
        **_lengths(kind, before[rows], "_before"),
    }


def touch_rows(result: ContactResult, contacts: ContactSet) -> dict:
    """{kind: {n, target, joint_values, distance_m | point_m, tilt_rad (flush), and the same
    ``_before``}} of ``contacts``, in the order :class:`ContactSet` keeps them."""
    residuals = (touch_residuals(result, contacts, "before"), touch_residuals(result, contacts))
    values = data_values(result.fit.nominal, contacts.probe())
    return {
        kind: _kind_rows(kind, residuals, contacts, values)
        for kind in dict.fromkeys(contacts.kinds)
    }


def contact_rows_dict(
    result: ContactResult, contacts: ContactSet, held_out: ContactSet | None = None
) -> dict:
    """The contact report's ``rows``: ``joints`` (the order of every ``joint_values`` row), their
    ``joint_units``, ``calibration`` (the touches fitted) and ``validation`` (held-out ones)."""
    model = result.fit.nominal
    out = {
        "joints": list(model.joints),
        "joint_units": ["m" if k == "prismatic" else "rad" for k in model.joint_kinds],
        "calibration": touch_rows(result, contacts),
    }
    if held_out is not None:
        out["validation"] = touch_rows(result, held_out)
    return out
