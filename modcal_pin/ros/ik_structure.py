"""The axis structure closed-form IK solvers rely on, before and after a calibration.

Analytic solvers assume relations between consecutive joint axes: a UR's shoulder_lift, elbow and
wrist_1 axes parallel, a spherical wrist's axes meeting in a point, axes at right angles. A
calibration moves every axis a little, so these relations hold only approximately afterwards. For
each pair of consecutive revolute axes (a joint and its parent joint) that is nominally parallel,
intersecting or perpendicular, this module measures, in the parent joint's frame (so independent of
the configuration):

* parallel: the angle between the axes [rad];
* intersecting: the common-normal distance between the axis lines [m];
* perpendicular: the angle's departure from pi/2 [rad];

with its standard deviation from the calibration's covariance (the measure linearised numerically
in the robot's error parameters) and whether the calibrated value is beyond 3 std of zero: then the
data say the relation is broken, and a solver assuming it is off by that much.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..engine.contact_fit import ContactResult
from ..engine.error_geometry import ErrorParameters, apply_errors
from ..engine.error_model import ErrorLayout
from ..engine.identify import CalibrationResult
from ..robot.model import KinematicModel

NOMINAL_TOLERANCE = 1e-6  # m, rad: a nominal relation holds when it is this close
STEP = 1e-7  # m, rad: finite-difference step of the linearisation
UNITS = {"parallel": "rad", "intersecting": "m", "perpendicular": "rad"}


@dataclass(frozen=True)
class AxisRelation:
    """One relation of two consecutive joint axes: ``nominal`` and ``calibrated`` deviation (unit
    ``unit``), ``std`` of the calibrated one (None without a covariance) and ``broken`` (beyond 3
    std)."""

    parent: str
    child: str
    relation: str
    nominal: float
    calibrated: float
    std: float | None

    @property
    def unit(self) -> str:
        return UNITS[self.relation]

    @property
    def broken(self) -> bool:
        return self.std is not None and abs(self.calibrated) > 3.0 * self.std

    def as_dict(self) -> dict:
        return {
            "joints": [self.parent, self.child],
            "relation": self.relation,
            "unit": self.unit,
            "before": self.nominal,
            "after": self.calibrated,
            "std": self.std,
            "broken": self.broken,
        }

    def text(self) -> str:
        unit = "mm" if self.unit == "m" else "mrad"
        what = {
            "parallel": "from parallel",
            "intersecting": "apart (common normal)",
            "perpendicular": "from perpendicular",
        }[self.relation]
        std = "" if self.std is None else f" (std {self.std * 1e3:.2g} {unit})"
        return (
            f"the axes of {self.parent} and {self.child} are {abs(self.calibrated) * 1e3:.4g} "
            f"{unit} {what}{std}; a closed-form IK assuming them {self.relation} is off by that"
        )


def _pairs(model: KinematicModel) -> list[tuple[int, int]]:
    """(parent, child) Pinocchio joint ids of consecutive revolute chain joints."""
    s = model.structure
    revolute = {j for j, kind in zip(model.joint_ids, model.joint_kinds) if kind != "prismatic"}
    return [
        (int(s.joint_parents[j]), j)
        for j in model.joint_ids
        if j in revolute and int(s.joint_parents[j]) in revolute
    ]


def _line(twist: np.ndarray, placement: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Direction and closest point to the origin of a revolute joint's axis, moved by
    ``placement``."""
    w, v = twist[3:], twist[:3]
    return placement[:3, :3] @ w, placement[:3, :3] @ np.cross(w, v) + placement[:3, 3]


def _measures(model: KinematicModel, parent: int, child: int) -> dict[str, float]:
    """Angle from parallel, signed distance of the common normal and signed departure from a right
    angle."""
    s = model.structure
    w1, p1 = _line(s.joint_twists[parent], np.eye(4))
    w2, p2 = _line(s.joint_twists[child], s.joint_placements[child])
    normal = np.cross(w1, w2)
    sine = float(np.linalg.norm(normal))
    if sine > NOMINAL_TOLERANCE:
        distance = float((p2 - p1) @ normal / sine)
    else:
        distance = float(np.linalg.norm(np.cross(p2 - p1, w1)))
    return {
        "parallel": float(np.arcsin(min(sine, 1.0))),
        "intersecting": distance,
        "perpendicular": float(np.arcsin(np.clip(w1 @ w2, -1.0, 1.0))),
    }


def nominal_relations(model: KinematicModel) -> list[tuple[int, int, str]]:
    """The (parent, child, relation) that hold in ``model`` to :data:`NOMINAL_TOLERANCE`."""
    out = []
    for parent, child in _pairs(model):
        values = _measures(model, parent, child)
        parallel = values["parallel"] < NOMINAL_TOLERANCE
        if parallel:
            out.append((parent, child, "parallel"))
        if not parallel and abs(values["intersecting"]) < NOMINAL_TOLERANCE:
            out.append((parent, child, "intersecting"))
        if abs(values["perpendicular"]) < NOMINAL_TOLERANCE:
            out.append((parent, child, "perpendicular"))
    return out


def axis_relations(
    nominal: KinematicModel,
    calibrated: KinematicModel,
    result: CalibrationResult | ContactResult | None = None,
) -> list[AxisRelation]:
    """The nominal relations of ``nominal`` measured on both models; with ``result`` (the
    calibration that made ``calibrated``) the std of each calibrated value."""
    relations = nominal_relations(nominal)
    std = _stds(calibrated, relations, result) if result is not None else [None] * len(relations)
    names = nominal.structure.joint_names
    return [
        AxisRelation(
            names[parent],
            names[child],
            kind,
            _measures(nominal, parent, child)[kind],
            _measures(calibrated, parent, child)[kind],
            sd,
        )
        for (parent, child, kind), sd in zip(relations, std)
    ]


def structure_summary(relations: list[AxisRelation]) -> str | None:
    """One line when calibrated relations are broken (beyond 3 std), naming the largest; else
    None."""
    broken = [r for r in relations if r.broken]
    if not broken:
        return None
    worst = max(broken, key=lambda r: abs(r.calibrated) / (r.std or 1.0))
    return (
        f"analytic IK: {len(broken)} of {len(relations)} nominal axis relations no longer hold "
        f"beyond 3 std (the report's ik_structure); e.g. {worst.text()}"
    )


def robot_covariance(result: CalibrationResult | ContactResult) -> np.ndarray:
    """The covariance of the robot's error parameters (``result.fit.layout`` order) [m, rad] of
    a tracker or a contact calibration."""
    if isinstance(result, ContactResult):
        return result.robot_covariance()
    full = list(result.statistics.full_layout.names)
    index = [full.index(name) for name in result.fit.layout.names]
    return np.asarray(result.statistics.covariance)[np.ix_(index, index)]


def _parallel_components(model: KinematicModel, parent: int, child: int) -> list[float]:
    """The child axis's direction across the parent's, on two fixed unit vectors normal to the
    parent axis: zero exactly when parallel, and smooth there (the angle itself is a cone)."""
    s = model.structure
    w1 = _line(s.joint_twists[parent], np.eye(4))[0]
    w2 = _line(s.joint_twists[child], s.joint_placements[child])[0]
    e1 = np.cross(w1, np.eye(3)[int(np.argmin(np.abs(w1)))])
    e1 /= np.linalg.norm(e1)
    return [float(w2 @ e1), float(w2 @ np.cross(w1, e1))]


def relation_values(
    model: KinematicModel, relations: Sequence[tuple[int, int, str]], smooth: bool = False
) -> np.ndarray:
    """The measures of (parent, child, relation) triples on ``model``; ``smooth``: each parallel
    relation as its two components across the parent axis instead of the angle."""
    out: list[float] = []
    for parent, child, kind in relations:
        if smooth and kind == "parallel":
            out.extend(_parallel_components(model, parent, child))
        else:
            out.append(_measures(model, parent, child)[kind])
    return np.array(out)


def relation_gradient(
    model: KinematicModel,
    relations: Sequence[tuple[int, int, str]],
    layout: ErrorLayout,
    smooth: bool = False,
) -> np.ndarray:
    """d measures / d error parameters (right-multiplied on ``model``'s origins), by forward
    differences."""
    base = relation_values(model, relations, smooth)
    gradient = np.zeros((base.size, layout.size))
    for k in range(layout.size):
        step = np.zeros(layout.size)
        step[k] = STEP
        moved = apply_errors(model, ErrorParameters(layout, step))
        gradient[:, k] = (relation_values(moved, relations, smooth) - base) / STEP
    return gradient


def _stds(
    calibrated: KinematicModel, relations: list, result: CalibrationResult | ContactResult
) -> list[float | None]:
    """Std of each relation's measure: its numerical gradient in the robot's error parameters
    (right-multiplied on the calibrated origins), through the covariance's robot block."""
    if not relations:
        return []
    gradient = relation_gradient(calibrated, relations, result.fit.layout)
    variance = np.einsum("ri,ij,rj->r", gradient, robot_covariance(result), gradient)
    return [float(np.sqrt(max(v, 0.0))) for v in variance]
