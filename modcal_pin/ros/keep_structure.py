"""A calibration with the analytic-IK axis structure kept: the nominal relations held exactly.

The free calibration moves each axis a little, so the parallel / intersecting / perpendicular
relations a closed-form IK solver assumes no longer hold (:mod:`modcal_pin.ros.ik_structure`).
:func:`keep_structure` moves the free solution to the nearest point, in the metric of the
calibration's own covariance, where every nominal relation g holds: the constrained least-squares
step ``d = -C J^T (J C J^T)^-1 g`` (C the robot parameters' covariance, J = dg/dparameters),
repeated until g vanishes. It is the exact constrained minimum of the weighted cost's quadratic
approximation around the free fit (Gauss-Newton's own model of it), not a new solve. The cost of
the constraint in units of the noise variance is ``g^T (J C J^T)^-1 g``: under the hypothesis that
the robot has the structure, chi-square with one degree of freedom per constraint (a parallel
pair is two: the axis may tilt two ways).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..engine.error_geometry import ErrorParameters, apply_errors
from ..engine.error_model import ErrorLayout
from ..engine.identify import CalibrationResult
from ..exceptions import ModcalError
from ..robot.model import KinematicModel
from .ik_structure import nominal_relations, relation_gradient, relation_values, robot_covariance

TOLERANCE = 1e-12  # m, rad: a relation this close to zero holds
MAX_STEPS = 10


@dataclass(frozen=True)
class KeptStructure:
    """``calibrated``: the robot with the relations held; ``relations``: how many; ``chi_square``:
    the cost of holding them in units of the noise variance; ``steps`` taken; ``largest_change``:
    the largest parameter change from the free fit (m or rad)."""

    calibrated: KinematicModel
    relations: int
    chi_square: float
    steps: int
    largest_change: float


def keep_structure(result: CalibrationResult) -> KeptStructure:
    """The calibration of ``result`` moved to hold every nominal axis relation of its robot, in the
    metric of its covariance."""
    relations = nominal_relations(result.fit.nominal)
    if not relations:
        return KeptStructure(result.fit.calibrated, 0, 0.0, 0, 0.0)
    return hold_relations(
        result.fit.calibrated, relations, result.fit.layout, robot_covariance(result)
    )


def hold_relations(
    model: KinematicModel,
    relations: Sequence[tuple[int, int, str]],
    layout: ErrorLayout,
    metric: np.ndarray,
) -> KeptStructure:
    """``model`` moved by error parameters of ``layout`` (right-multiplied on its origins) to the
    point nearest in ``metric`` (a covariance: the inverse of the distance's weight) where the
    (parent, child, relation) triples hold to :data:`TOLERANCE`."""
    chi_square, total = None, np.zeros(layout.size)
    for steps in range(MAX_STEPS + 1):
        g = relation_values(model, relations, smooth=True)
        if np.abs(g).max() <= TOLERANCE:
            return KeptStructure(
                model, len(relations), float(chi_square or 0.0), steps, float(np.abs(total).max())
            )
        J = relation_gradient(model, relations, layout, smooth=True)
        y = np.linalg.lstsq(J @ metric @ J.T, g, rcond=1e-12)[0]
        if chi_square is None:
            chi_square = float(g @ y)
        step = -metric @ J.T @ y
        total += step
        model = apply_errors(model, ErrorParameters(layout, step))
    raise ModcalError(
        f"the nominal axis relations cannot all be held ({len(relations)} relations, still "
        f"{np.abs(g).max():.3g} off after {MAX_STEPS} steps): the "
        "data do not determine some of them"
    )
