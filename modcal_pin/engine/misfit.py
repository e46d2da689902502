"""Is the fit a calibration at all? Residuals against the noise, corrections against the tolerances.

After a fit, each noise group's residuals are compared with its noise level:

* stated noise: the residuals' robust spread (median absolute deviation, so a few outliers do not
  count) over the stated standard deviation. :data:`MILD_RATIO` times or more is a warning that
  says so in numbers; :data:`GROSS_RATIO` times or more is a gross misfit;
* estimated noise (none stated): the estimate itself against what a measuring device gives at
  worst (:data:`DEVICE_LIMIT_M`, :data:`DEVICE_LIMIT_RAD` per axis); beyond is a gross misfit.

A robot correction beyond :data:`CORRECTION_RATIO` times its tolerance is a gross misfit too: no
assembly is that far from its drawing. A gross misfit names the causes its data show
(:func:`likely_causes`): mirrored or swapped position columns, another length unit, scalar-first
quaternions, device-frame data given as robot-frame data, else the wrong robot or tool frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..measurements.measurement_set import MeasurementSet
from ..robot.model import KinematicModel
from ..robot.spatial import matrix_to_quaternion, quaternion_to_matrix, rotation_angle
from .diagnostics import predict
from .error_model import ErrorLayout
from .noise_groups import NoiseGroup
from .objective import robust_spread
from .priors import Tolerances

MILD_RATIO = 4.0
GROSS_RATIO = 20.0
DEVICE_LIMIT_M = 0.01  # per axis: worse than any tracker, motion capture or camera rig
DEVICE_LIMIT_RAD = 0.1
CORRECTION_RATIO = 10.0
CLEARLY_BETTER = 0.5  # an alternative reading of the data fits at most this fraction of the RMS


@dataclass(frozen=True)
class Misfit:
    """The verdict on a fit: ``gross`` (not a calibration), the findings in words, and the
    residual-to-noise ratio of each group with stated noise."""

    gross: bool
    findings: tuple[str, ...]
    ratios: dict

    def as_dict(self) -> dict:
        return {
            "gross": self.gross,
            "findings": list(self.findings),
            "noise_ratios": dict(self.ratios),
        }


def _ratio_findings(
    groups, residuals: np.ndarray, weights: np.ndarray, noise: dict
) -> tuple[list, list, dict]:
    """(gross findings, mild findings, ratios) of the groups against their noise."""
    gross, mild, ratios = [], [], {}
    for group in groups:
        stated = group.kind in noise["given"] and isinstance(noise["given"][group.kind], float)
        unit, scale = ("mm", 1e3) if group.kind == "position" else ("mrad", 1e3)
        if stated:
            part = residuals[group.rows, group.components] * weights[group.rows, group.components]
            ratio = robust_spread(part)
            ratios[group.name] = ratio
            text = (
                f"the {group.name} residuals are {ratio:.3g}x the stated noise "
                f"({noise['given'][group.kind] * scale:g} {unit} per axis)"
            )
            if ratio >= GROSS_RATIO:
                gross.append(text)
            elif ratio >= MILD_RATIO:
                mild.append(text + ": the noise is understated, or the model misses something")
        else:
            estimate = noise["estimated"].get(group.name)
            limit = DEVICE_LIMIT_M if group.kind == "position" else DEVICE_LIMIT_RAD
            if estimate is not None and estimate > limit:
                gross.append(
                    f"the {group.name} noise is estimated at {estimate * scale:.3g} {unit} per axis, "
                    f"beyond any measuring device ({limit * scale:g} {unit})"
                )
    return gross, mild, ratios


def correction_findings(
    names: Sequence[str], values: np.ndarray, is_length: np.ndarray, std: np.ndarray
) -> list[str]:
    """Robot corrections beyond :data:`CORRECTION_RATIO` times their tolerance ``std``."""
    out = []
    beyond = np.abs(values) > CORRECTION_RATIO * std
    for k in np.flatnonzero(beyond)[:5]:
        unit, scale = ("mm", 1e3) if is_length[k] else ("mrad", 1e3)
        out.append(
            f"{names[k]} moved {values[k] * scale:.4g} {unit}, {abs(values[k]) / std[k]:.3g}x its "
            f"tolerance of {std[k] * scale:g} {unit}"
        )
    return out


def verdict(
    groups: tuple[NoiseGroup, ...],
    residuals: np.ndarray,
    weights: np.ndarray,
    noise: dict,
    corrections: list[str],
) -> Misfit:
    """The :class:`Misfit` of a fit: its noise groups (:mod:`~modcal_pin.engine.variance_components`),
    residuals (N, k) and final weights, ``noise`` (the result's), and the findings of
    :func:`robot_corrections` (corrections far beyond their tolerances, always gross)."""
    gross, mild, ratios = _ratio_findings(groups, residuals, weights, noise)
    gross += corrections
    return Misfit(bool(gross), tuple(gross or mild), ratios)


def robot_corrections(layout: ErrorLayout, values: np.ndarray, tolerances: Tolerances) -> list[str]:
    """:func:`correction_findings` of the robot's parameters ``values`` of ``layout`` (the
    registration left out) against ``tolerances``."""
    robot = ~layout.is_registration
    return correction_findings(
        np.array(layout.names)[robot],
        values[robot],
        layout.is_length[robot],
        tolerances.std(layout)[robot],
    )


def _kabsch_rms(
    P: np.ndarray, Q: np.ndarray, proper: bool, with_scale: bool = False
) -> tuple[float, float]:
    """RMS of ``Q - (s R P + t)`` for the best rotation R (``proper``) or reflection, and that s."""
    p, q = P - P.mean(axis=0), Q - Q.mean(axis=0)
    U, S, Vt = np.linalg.svd(q.T @ p)
    d = np.ones(3)
    d[2] = 1.0 if (np.linalg.det(U @ Vt) > 0) == proper else -1.0
    R = U @ np.diag(d) @ Vt
    s = float(np.sum(S * d) / max(np.sum(p * p), 1e-300)) if with_scale else 1.0
    return float(np.sqrt(np.mean(np.sum((q - s * p @ R.T) ** 2, axis=1)))), s


def _scalar_first(rotations: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) as they would be had the file's quaternions been (w, x, y, z)."""
    q = matrix_to_quaternion(rotations)
    return quaternion_to_matrix(np.column_stack([q[:, 1], q[:, 2], q[:, 3], q[:, 0]]))


def _orientation_rms(R_pred: np.ndarray, R_meas: np.ndarray) -> float:
    """RMS angle after the best constant rotation between the two sets (chordal mean)."""
    U, _, Vt = np.linalg.svd(np.sum(R_meas @ np.swapaxes(R_pred, 1, 2), axis=0))
    C = U @ np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    return float(np.sqrt(np.mean(rotation_angle(np.swapaxes(C @ R_pred, 1, 2) @ R_meas) ** 2)))


def likely_causes(
    model: KinematicModel, data: MeasurementSet, measure: str, known_base: bool
) -> list[str]:
    """What the data show of a gross misfit, from the nominal robot's predictions at the data rows."""
    predicted = predict(model, data)
    P, Q = predicted[:, :3, 3], data.positions
    causes = []
    direct = float(np.sqrt(np.mean(np.sum((Q - P) ** 2, axis=1))))
    proper, _ = _kabsch_rms(P, Q, True)
    mirrored, _ = _kabsch_rms(P, Q, False)
    scaled, s = _kabsch_rms(P, Q, True, with_scale=True)
    if mirrored < CLEARLY_BETTER * proper:
        causes.append(
            f"the points fit {proper / mirrored:.3g}x better mirrored: two position columns swapped or "
            "one negated (check the x, y, z columns)"
        )
    if scaled < CLEARLY_BETTER * proper and not 0.67 < s < 1.5:
        causes.append(
            f"the points fit best scaled by {s:.4g}: another length unit (--position-units) or "
            "another robot"
        )
    if known_base and proper < CLEARLY_BETTER * direct:
        causes.append(
            "the data fit far better in a frame of their own: they look like device-frame data, "
            "so drop --known-base"
        )
    if measure == "pose" and data.rotations is not None:
        as_given = _orientation_rms(predicted[:, :3, :3], data.rotations)
        swapped = _orientation_rms(predicted[:, :3, :3], _scalar_first(data.rotations))
        if swapped < CLEARLY_BETTER * as_given:
            causes.append(
                "the orientations fit far better read scalar-first: the file's quaternions look like "
                "(qw, qx, qy, qz); modcal reads qx, qy, qz, qw"
            )
    if not causes:
        causes.append(
            "no column or frame mix-up shows: check the robot (URDF or name), the measured --tool frame, "
            "that the joint columns are the URDF's joints in its units (--joint-units), and the marker"
        )
    return causes
