"""The planes, points and tool points a contact fit estimated, as the report gives them, with
their standard deviations from the fit's covariance (first order, SI) and whether the contacts
see each one alone.

* A plane's block moves its frame ``T_P <- T_P Exp(0, 0, dz, rx, ry, 0)``
  (:mod:`modcal_pin.engine.contact_parameterisation`): its normal ``n`` turns by
  ``ry x_P - rx y_P`` and its offset ``d = n . o_P`` changes by
  ``dz - rx (y_P . o_P) + ry (x_P . o_P)`` (``x_P, y_P``: the frame's axes, ``o_P``: its origin,
  near the touches). The normal's two tilts [rad] are given about the principal axes of their
  covariance (``tilt_axes``: unit vectors normal to ``n`` in the chain's base frame), the larger
  first; the offset's std [m] is that of ``offset_m``, the tilts' lever arm about the base
  frame's origin included.
* A fixed point's block moves it by ``R_Q (dx, dy, dz)``: ``std_m`` per base-frame axis [m].
* A tool point's (tip) block moves it by ``R_M (dx, dy, dz)`` in the measured frame
  (``R_M``: the tip's rotation): ``std_m`` per axis of the measured frame [m].

A quantity is seen alone when its gradient has no part along the directions the data cannot see
(the fit's null space; :data:`~modcal_pin.engine.diagnostics.NEGLIGIBLE` after normalising). A
plane's offset from flush contacts alone trades against the tool's length along its normal: its
std is then the one within the gauge the report names (``unidentifiable``), and its
``identifiable`` flag is false.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contact_parameterisation import ContactParameterisation
from .diagnostics import NEGLIGIBLE
from .error_model import ErrorLayout


@dataclass(frozen=True, eq=False)
class Uncertainty:
    """A fit's ``covariance`` (n, n) over ``layout`` (SI), the directions it cannot see
    (``null`` (d, n), orthonormal rows over the solver's scaled parameters) and the solver's
    ``scale`` (n,) (SI value = scale x scaled value)."""

    layout: ErrorLayout
    covariance: np.ndarray
    null: np.ndarray
    scale: np.ndarray

    def columns(self, kind: str, name: str) -> slice:
        """The parameters of block (``kind``, ``name``)."""
        for block, columns in zip(self.layout.blocks, self.layout.slices):
            if (block.kind, block.name) == (kind, name):
                return columns
        raise KeyError(f"no {kind} block {name!r} in the fit's layout")

    def spread(self, columns: slice, gradient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The std (k,) of k first-order functions of the block's parameters (``gradient``
        (k, block size), SI) and whether the data see each alone (k,)."""
        C = self.covariance[columns, columns]
        variance = np.einsum("kb,bc,kc->k", gradient, C, gradient)
        std = np.sqrt(np.maximum(variance, 0.0))
        if not self.null.size:
            return std, np.ones(len(gradient), bool)
        scaled = gradient * self.scale[columns]
        along = np.linalg.norm(scaled @ self.null[:, columns].T, axis=1)
        return std, along <= NEGLIGIBLE * np.linalg.norm(scaled, axis=1)


def target_entries(
    param: ContactParameterisation, T: np.ndarray, uncertainty: Uncertainty | None = None
) -> dict:
    """{"planes": {name: {normal, offset_m}}, "points": {name: {xyz}}, "markers": {frame: {xyz,
    matrix}}} of the contacts' parameterisation at its point ``T`` (its own blocks); with
    ``uncertainty``, each estimated one's std and identifiable flags too."""
    planes, points = {}, {}
    for name, k in param.target_blocks.items():
        frame = T[k]
        if param.layout.blocks[k].kind == "plane":
            planes[name] = _plane(frame, name, uncertainty)
        else:
            points[name] = {"xyz": frame[:3, 3].tolist()}
            if uncertainty is not None:
                points[name].update(_spread("point", name, frame, uncertainty))
    markers = {}
    for key, M in zip(param.keys, param.registration(T).markers):
        markers[key] = {"xyz": M[:3, 3].tolist(), "matrix": M.tolist()}
        if uncertainty is not None and key in param.marker_blocks:
            markers[key].update(_spread("tip", key, M, uncertainty))
    return {"planes": planes, "points": points, "markers": markers}


def _plane(frame: np.ndarray, name: str, uncertainty: Uncertainty | None) -> dict:
    """A plane's normal and offset (``n . p = offset_m``), with their std when known."""
    x, y, n, o = frame[:3, 0], frame[:3, 1], frame[:3, 2], frame[:3, 3]
    entry: dict = {"normal": n.tolist(), "offset_m": float(n @ o)}
    if uncertainty is None:
        return entry
    columns = uncertainty.columns("plane", name)  # (dz, rx, ry)
    tilts = uncertainty.covariance[columns, columns][1:, 1:]
    U = np.linalg.eigh(tilts)[1][:, ::-1]  # principal tilt directions, the larger first
    gradient = np.array([[1.0, -(y @ o), x @ o], [0.0, *U[:, 0]], [0.0, *U[:, 1]]])
    std, seen = uncertainty.spread(columns, gradient)
    entry["std"] = {
        "offset_m": float(std[0]),
        "tilt_rad": std[1:].tolist(),
        "tilt_axes": (frame[:3, :2] @ U).T.tolist(),
    }
    entry["identifiable"] = {"offset_m": bool(seen[0]), "tilt_rad": [bool(s) for s in seen[1:]]}
    return entry


def _spread(kind: str, name: str, frame: np.ndarray, uncertainty: Uncertainty) -> dict:
    """``std_m`` (3,) and ``identifiable`` (3,) of a point's or tip's position, per axis of the
    frame it is given in (a point: the base frame; a tip: the measured frame)."""
    columns = uncertainty.columns(kind, name)
    gradient = np.zeros((3, columns.stop - columns.start))
    gradient[:, :3] = frame[:3, :3]  # the translation moves the position by R dt
    std, seen = uncertainty.spread(columns, gradient)
    return {"std_m": std.tolist(), "identifiable": [bool(s) for s in seen]}
