"""A plan of touches rehearsed: the true robot makes each planned touch, as a lab would.

From each planned configuration (found on the NOMINAL robot, :mod:`.contact_plans`) the true robot
moves to the nearest touch of its target where the contact noise puts it, and the joints it then
reads are the measurement (:mod:`modcal_pin.measurements.contacts`). The noise is that of
:mod:`.contact_campaign`: a plane moved by ``N(0, noise_m)`` along its normal and, for flush
touches, tilted by ``N(0, noise_rad)`` about two axes through the touched point; a point moved
by ``N(0, noise_m)`` per axis; a ballbar's true length ``N(length, noise_m)``, the second touch
of a pair moved onto it from its planned configuration. A touch the true robot cannot make
within its joint limits is an error naming the row.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ModcalError
from ..measurements.contacts import ContactSet
from ..robot.model import KinematicModel
from .contact_ik import solve, within_limits
from .contact_plans import ContactTargets
from .contact_simulation import Plane, plane_contacts_near, point_contacts_near


def rehearse(
    truth: KinematicModel,
    touches: ContactSet,
    targets: ContactTargets,
    marker: np.ndarray,
    noise: tuple[float, float],
    rng: np.random.Generator,
) -> ContactSet:
    """The planned ``touches`` as ``truth`` makes them with its tool point at ``marker`` (3,) [m]
    and the contact ``noise`` (m, rad): the same rows, kinds and targets, the true joint readings
    (distance rows keep the planned bar length, as a lab records the bar's calibrated one)."""
    if targets.kind == "distance":
        values = _pairs(truth, touches, marker, noise[0], rng)
    else:
        values = np.array(
            [
                _touch(truth, start, (targets, name), (marker, noise, rng), row)
                for row, (start, name) in enumerate(
                    zip(touches.joint_values, touches.targets), start=1
                )
            ]
        )
    return ContactSet(
        touches.joint_names,
        values,
        touches.kinds,
        touches.targets,
        touches.axes,
        touches.distance_m,
        touches.frames,
    )


def _touch(
    truth: KinematicModel, start: np.ndarray, aim: tuple, how: tuple, row: int
) -> np.ndarray:
    """One touch of the target ``aim`` = (targets, name) from ``start``; ``how`` = (marker,
    noise, rng)."""
    targets, name = aim
    marker, (noise_m, noise_rad), rng = how
    if targets.kind == "point":
        if name not in targets.points:
            raise ModcalError(f"touch {row}: target {name!r} is not among the plan's points")
        met = np.asarray(targets.points[name], float) + rng.normal(0.0, noise_m, 3)
        found, ok = point_contacts_near(truth, met, start[None], marker)
    else:
        if name not in targets.planes:
            raise ModcalError(f"touch {row}: target {name!r} is not among the plan's planes")
        plane = targets.planes[name]
        pose = truth.frame_placements(start[None])[0]
        near = pose[:3, :3] @ marker + pose[:3, 3]
        foot = near - plane.signed_distance(near) * plane.normal  # tilted about the touch
        normal = plane.normal.copy()
        if targets.kind == "flush" and noise_rad:
            normal = normal + rng.normal(0.0, noise_rad, 3)
            normal -= (normal @ plane.normal - 1.0) * plane.normal  # a tilt, no stretch
        met = Plane.through(foot + rng.normal(0.0, noise_m) * plane.normal, normal)
        axis = targets.axis if targets.kind == "flush" else None
        found, ok = plane_contacts_near(truth, met, start[None], marker, axis)
    if not ok[0]:
        raise ModcalError(
            f"touch {row} ({name}): the true robot cannot make it within its joint limits near "
            "the planned configuration"
        )
    return found[0]


def _pairs(
    truth: KinematicModel, touches: ContactSet, marker: np.ndarray, noise_m: float, rng
) -> np.ndarray:
    """Each pair's first configuration as planned, its second moved onto the sphere of the bar's
    true length around the first's tool point."""
    assert touches.distance_m is not None
    values = touches.joint_values.copy()
    firsts, seconds = np.arange(0, len(values), 2), np.arange(1, len(values), 2)
    poses = truth.frame_placements(values[firsts])
    centres = poses[:, :3, :3] @ marker + poses[:, :3, 3]
    lengths = touches.distance_m[firsts] + rng.normal(0.0, noise_m, len(firsts))

    def residual(poses: np.ndarray, rows: np.ndarray) -> np.ndarray:
        tips = poses[..., :3, :3] @ marker + poses[..., :3, 3]
        offsets = tips - centres[rows][:, None, :]
        return np.linalg.norm(offsets, axis=-1, keepdims=True) - lengths[rows][:, None, None]

    found, converged = solve(truth, residual, values[seconds])
    found, inside = within_limits(truth, found)
    bad = np.flatnonzero(~(converged & inside))
    if bad.size:
        raise ModcalError(
            f"pair {touches.targets[seconds[bad[0]]]}: the true robot cannot make its second "
            "touch within its joint limits near the planned configuration"
        )
    values[seconds] = found
    return values
