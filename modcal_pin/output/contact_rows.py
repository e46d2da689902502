"""Per-touch residuals of a contact calibration, for its report's ``rows`` section.

Each touch is scored by the calibrated robot, its tool points and the planes and points the
calibration estimated (the fit's own residuals on its rows; the same model on held-out rows). Per
kind: ``distance_m``, the signed distance from the plane (``plane``, ``flush``) or the error of a
ballbar length (``distance``, one value a pair, at its first row); ``tilt_rad``, the angle between
a flush row's tool axis and the plane's normal; ``point_m``, the distance from a fixed point. Joint
values are the readings (rad or m).
"""

from __future__ import annotations

import numpy as np

from ..engine.contact_fit import ContactResult
from ..engine.contact_parameterisation import ContactParameterisation, KnownTargets
from ..engine.options import IdentifyOptions
from ..measurements.contacts import ContactSet
from ..measurements.joint_values import data_values
from .residual_rows import json_floats


def touch_residuals(result: ContactResult, contacts: ContactSet) -> np.ndarray:
    """The residuals (N, 3) of ``contacts`` against ``result`` (m and rad, the solver's
    components: :mod:`modcal_pin.engine.contact_parameterisation`)."""
    known = KnownTargets(
        {name: (np.array(p["normal"]), p["offset_m"]) for name, p in result.planes.items()},
        {name: np.array(p["xyz"]) for name, p in result.points.items()},
    )
    fit = result.fit
    param = ContactParameterisation(
        fit.nominal, contacts, fit.layout, IdentifyOptions(), False, known
    )
    T = param.nominal_transforms.copy()
    for key, k in param.marker_blocks.items():
        T[k] = np.array(result.markers[key]["matrix"])
    return param.evaluate(fit.calibrated, T, np.zeros(len(param.layout.blocks))).residuals


def _kind_rows(kind: str, residuals: np.ndarray, contacts: ContactSet, values: np.ndarray) -> dict:
    rows = contacts.rows_of(kind)
    if kind == "distance":
        rows = rows[::2]  # a pair's residual is on its first row
    r = residuals[rows]
    out: dict = {
        "n": len(rows),
        "target": [contacts.targets[i] for i in rows],
        "joint_values": [json_floats(v) for v in values[rows]],
    }
    if kind == "point":
        out["point_m"] = json_floats(np.linalg.norm(r, axis=1))
    else:
        out["distance_m"] = json_floats(r[:, 0])
    if kind == "flush":
        out["tilt_rad"] = json_floats(np.linalg.norm(r[:, 1:], axis=1))
    return out


def touch_rows(result: ContactResult, contacts: ContactSet) -> dict:
    """{kind: {n, target, joint_values, distance_m | point_m, tilt_rad (flush)}} of
    ``contacts``, in the order :class:`ContactSet` keeps them."""
    residuals = touch_residuals(result, contacts)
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
