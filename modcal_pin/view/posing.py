"""Where the view's robots stand: the configuration both are drawn at (given, a data row, the
data row closest to the median, else the zero configuration clipped to the limits), the
calibrated robot's exaggeration (its change scaled so it shows) and, with compliances, its sag
(exaggerated alike), and the robots posed."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidValueError
from ..robot.model import KinematicModel
from .framing import half_diagonal, nice_floor
from .geometry import Part, part_poses, robot_parts, skeleton
from .options import ViewOptions
from .sag import Sag

log = logging.getLogger(__name__)


def choose_configuration(
    model: KinematicModel, data_values: np.ndarray | None, options: ViewOptions
) -> tuple[np.ndarray, str]:
    """The chain-joint values (J,) [rad, m] to draw at and where they came from ("given", "data
    row", "data" or "zero")."""
    if options.configuration is not None:
        values = np.asarray(options.configuration)
        if values.shape != (model.n_joints,):
            raise InvalidValueError(
                f"configuration has {values.size} values; the robot has {model.n_joints} chain "
                f"joints {list(model.joints)} (rad or m, in that order)"
            )
        lo, hi = model.joint_limits()
        outside = [name for name, v, a, b in zip(model.joints, values, lo, hi) if not a <= v <= b]
        if outside:
            log.warning(
                "the view's configuration is outside the joint limits of %s", ", ".join(outside)
            )
        return values, "given"
    if options.pose_row is not None:
        if data_values is None or options.pose_row >= len(data_values):
            n = 0 if data_values is None else len(data_values)
            raise InvalidValueError(
                f"pose row {options.pose_row}: the data have {n} rows (0-based: 0 to {n - 1}); "
                "give data and one of their rows"
            )
        return data_values[options.pose_row].copy(), "data row"
    if data_values is not None:
        return data_values[median_row(model, data_values)].copy(), "data"
    lo, hi = model.joint_limits()
    values = np.clip(
        np.zeros(model.n_joints),
        np.where(np.isfinite(lo), lo, -np.inf),
        np.where(np.isfinite(hi), hi, np.inf),
    )
    return values, "zero"


def median_row(model: KinematicModel, data_values: np.ndarray) -> int:
    """The data row (of ``data_values`` (N, J)) closest to the median, in shares of each joint's
    range."""
    lo, hi = model.joint_limits()
    span = np.where(np.isfinite(hi - lo) & (hi - lo > 0), hi - lo, 1.0)
    distance = np.abs((data_values - np.median(data_values, axis=0)) / span).sum(axis=1)
    return int(np.argmin(distance))


def drawn_row(
    model: KinematicModel, data_values: np.ndarray | None, source: str, options: ViewOptions
) -> int | None:
    """The data row the robots are drawn at (``source`` from :func:`choose_configuration`), None
    when they stand at a given or the zero configuration."""
    if source == "data row":
        return options.pose_row
    if source == "data" and data_values is not None:
        return median_row(model, data_values)
    return None


def exaggerated(
    nominal: KinematicModel, calibrated: KinematicModel, factor: float
) -> KinematicModel:
    """The nominal robot with the calibration's change of each joint and frame placement scaled by
    ``factor``: ``M_nom Exp(factor log(M_nom^-1 M_cal))``."""
    if factor == 1.0:
        return calibrated
    a, b = nominal.pinocchio_model(), calibrated.pinocchio_model()
    out = a.copy()
    for j in range(1, a.njoints):
        out.jointPlacements[j] = a.jointPlacements[j] * pin.exp6(
            factor * pin.log6(a.jointPlacements[j].actInv(b.jointPlacements[j]))
        )
    for f in range(len(a.frames)):
        out.frames[f].placement = a.frames[f].placement * pin.exp6(
            factor * pin.log6(a.frames[f].placement.actInv(b.frames[f].placement))
        )
    return nominal.with_pinocchio_model(out)


def robot_points(parts: list[Part], poses: list, segments: list | None) -> np.ndarray:
    """The corners of the ``parts`` at their ``poses`` (4, 4), else the skeleton's ``segments``
    ends: the points (n, 3) [m] a robot's drawing reaches."""
    if parts:
        return np.vstack([(T[:3, :3] @ p.corners.T).T + T[:3, 3] for p, T in zip(parts, poses)])
    return np.vstack([np.array(s) for s in segments or []])


def exaggeration(
    parts: list[Part],
    calibrated: KinematicModel,
    values: np.ndarray,
    before: np.ndarray,
    options: ViewOptions,
) -> float:
    """The ghost's exaggeration: as given, else 1, 2, 5 x 10^k so that its largest displacement
    from the nominal robot's points ``before`` (:func:`robot_points`) is ~8 % of the robot."""
    if options.exaggeration is not None:
        return float(options.exaggeration)
    if not calibrated.rigid:
        return 1.0
    if parts:
        after = robot_points(parts, part_poses(parts, calibrated, values, "calibrated"), None)
    else:
        after = robot_points([], [], skeleton(calibrated, values))
    moved = float(np.max(np.linalg.norm(after - before, axis=1)))
    if moved <= 0.0:
        return 1.0
    return nice_floor(max(1.0, 0.08 * half_diagonal(before) / moved))


@dataclass(frozen=True, eq=False)
class PosedRobots:
    """The robots posed: parts (empty for a stick figure) at the nominal and the ghost's poses, or
    skeleton segments; the ghost's exaggeration and joint values (None without a ghost); the
    points (n, 3) [m] their drawing reaches."""

    parts: list[Part]
    missing: tuple
    nominal_poses: list
    ghost_poses: list | None
    nominal_skeleton: list | None
    ghost_skeleton: list | None
    exaggeration: float
    ghost_values: np.ndarray | None
    points: np.ndarray


def posed_robots(
    nominal: KinematicModel,
    calibrated: KinematicModel | None,
    values: np.ndarray,
    options: ViewOptions,
    sag: Sag | None,
) -> PosedRobots:
    """Both robots at ``values``; the ghost sagging by ``sag``, exaggerated with its geometry."""
    parts, missing = robot_parts(nominal)
    nominal_poses = part_poses(parts, nominal, values, "nominal") if parts else []
    nominal_skeleton = None if parts else skeleton(nominal, values)
    before = robot_points(parts, nominal_poses, nominal_skeleton)
    factor, ghost_poses, ghost_skeleton, points = 1.0, None, None, before
    ghost_values = None
    if calibrated is not None:
        true_values = values if sag is None else sag.ghost_values(values, 1.0)
        factor = exaggeration(parts, calibrated, true_values, before, options)
        ghost_values = values if sag is None else sag.ghost_values(values, factor)
        ghost = exaggerated(nominal, calibrated, factor)
        ghost_poses = part_poses(parts, ghost, ghost_values, "calibrated") if parts else None
        ghost_skeleton = None if parts else skeleton(ghost, ghost_values)
        points = np.vstack([before, robot_points(parts, ghost_poses or [], ghost_skeleton)])
    return PosedRobots(
        parts,
        tuple(missing),
        nominal_poses,
        ghost_poses,
        nominal_skeleton,
        ghost_skeleton,
        factor,
        ghost_values,
        points,
    )
