"""Configurations at which a true robot makes exact contacts: its tool point on a plane (flush with
it, a named tool axis along the plane's normal), at one fixed point from several orientations, or
two configurations whose tool points are a known distance apart (a ballbar).

Frames: everything is in the model's root frame, or in its base frame for a model seen from one
(:meth:`~modcal_pin.robot.model.KinematicModel.seen_from`). The tool point is the origin of the
model's first measured frame moved by ``marker`` (metres, in that frame). Each contact is the
inverse kinematics (:mod:`modcal_pin.planning.contact_ik`: the model's own forward kinematics,
damped least squares, within the joint limits) from a random configuration, so that contacts
spread as their starts do. All randomness comes from the ``rng`` the caller passes in.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import InvalidValueError, ModcalError, counted
from ..measurements.probe import random_configurations
from ..robot.model import KinematicModel
from .contact_ik import MAX_ROUNDS, Residual, gather, solve, within_limits

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

log = logging.getLogger(__name__)

# a tool axis by name: (its column in the rotation, its sign)
AXES = {s + a: ("xyz".index(a), -1.0 if s else 1.0) for a in "xyz" for s in ("", "-")}
DISTINCT_DEG = 10.0  # touches of a point whose approach axes differ by this much are distinct
APPROACH_AXIS = 2  # the tool frame's z axis is its approach direction
POOL_FACTOR = 4  # a fixed point's touches are picked from this many times as many contacts


@dataclass(frozen=True)
class Plane:
    """The points p with ``normal . p = offset``: ``normal`` (3,) a unit vector (normalised when
    given longer or shorter), ``offset`` [m], in the model's root (or base) frame."""

    normal: np.ndarray
    offset: float

    def __post_init__(self) -> None:
        normal = _vector(self.normal, "plane normal")
        length = float(np.linalg.norm(normal))
        if length < 1e-9:
            raise InvalidValueError(f"plane normal {normal.tolist()} has no direction")
        if not np.isfinite(self.offset):
            raise InvalidValueError(f"plane offset {self.offset!r}; it must be a finite number")
        normal = normal / length
        normal.setflags(write=False)
        object.__setattr__(self, "normal", normal)
        object.__setattr__(self, "offset", float(self.offset))

    @classmethod
    def through(cls, point: ArrayLike, normal: ArrayLike) -> Plane:
        """The plane through ``point`` (3,) [m] with ``normal`` (3,)."""
        unit = Plane(np.asarray(normal, dtype=float), 0.0).normal
        return cls(unit, float(unit @ _vector(point, "point on the plane")))

    def signed_distance(self, points: ArrayLike) -> np.ndarray:
        """``normal . p - offset`` [m] of points (..., 3): positive on the normal's side."""
        return np.asarray(points, dtype=float) @ self.normal - self.offset

    def __str__(self) -> str:
        n = ", ".join(f"{v:.4g}" for v in self.normal)
        return f"plane n = ({n}), d = {self.offset:.4g} m"


def _vector(value: ArrayLike, name: str) -> np.ndarray:
    try:
        vector = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} {value!r}; it must be 3 numbers") from None
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise InvalidValueError(f"{name} {value!r}; it must be 3 finite numbers")
    return vector


def _marker(marker: ArrayLike | None) -> np.ndarray:
    return np.zeros(3) if marker is None else _vector(marker, "marker")


def _count(n: int, what: str, least: int = 1) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < least:
        raise InvalidValueError(f"number of {what} {n!r}; it must be an integer >= {least}")
    return int(n)


def _tool_points(poses: np.ndarray, marker: np.ndarray) -> np.ndarray:
    """Tool points (..., 3) [m] of frame poses (..., 4, 4)."""
    return poses[..., :3, :3] @ marker + poses[..., :3, 3]


# -- residuals ---------------------------------------------------------------------------------
def _plane_residual(plane: Plane, marker: ArrayLike | None, axis: str | None) -> Residual:
    """The tool point's signed distance [m]; with ``axis``, also the named tool axis minus the
    plane's normal (3 components, |.| ~ the tilt in rad; zero only when they coincide). The
    request is checked first."""
    if not isinstance(plane, Plane):
        raise InvalidValueError(f"plane {plane!r}; it must be a Plane(normal, offset)")
    if axis is not None and axis not in AXES:
        raise InvalidValueError(f"tool axis {axis!r}; it must be one of {', '.join(AXES)}")
    offset = _marker(marker)

    def residual(poses: np.ndarray, rows: np.ndarray) -> np.ndarray:
        distance = plane.signed_distance(_tool_points(poses, offset))[..., None]
        if axis is None:
            return distance
        column, sign = AXES[axis]
        return np.concatenate([distance, sign * poses[..., :3, column] - plane.normal], axis=-1)

    return residual


def _point_residual(point: np.ndarray, marker: np.ndarray) -> Residual:
    """The tool point minus ``point`` (3,) [m]."""
    return lambda poses, rows: _tool_points(poses, marker) - point


def _sphere_residual(centres: np.ndarray, radius: float, marker: np.ndarray) -> Residual:
    """The tool point's distance from its row's centre (``centres`` (P, 3)) minus ``radius`` [m]."""

    def residual(poses: np.ndarray, rows: np.ndarray) -> np.ndarray:
        offsets = _tool_points(poses, marker) - centres[rows][:, None, :]
        return np.linalg.norm(offsets, axis=-1, keepdims=True) - radius

    return residual


# -- contacts ----------------------------------------------------------------------------------
def plane_contacts(
    truth: KinematicModel,
    plane: Plane,
    n: int,
    rng: np.random.Generator,
    marker: ArrayLike | None = None,
    axis: str | None = None,
) -> np.ndarray:
    """``n`` chain-joint value vectors (n, J) within the joint limits at which ``truth``'s tool
    point lies on ``plane`` (to 1e-12 m); with ``axis`` ("x", "-x", "y", "-y", "z", "-z") the
    named tool axis also equals the plane's normal ("-z": the tool's z axis is -normal), a flush
    contact (to 1e-12 rad). Each contact is the one nearest a random configuration, so they spread
    over the plane's reachable area and over orientations. A :class:`ModcalError` when fewer than
    ``n`` are found from up to 12 batches of starts (3 when none reaches the plane)."""
    n, residual = _count(n, "contacts"), _plane_residual(plane, marker, axis)
    found, tried = gather(truth, residual, n, rng)
    if len(found) < n:
        kind = "a plane" if axis is None else f"flush contacts (tool axis {axis} along the normal)"
        raise ModcalError(
            f"{plane} is out of reach of {truth.name}'s {truth.frames[0]} for {kind}: "
            f"{len(found)} of {counted(n, 'contact')} found within the joint limits from "
            f"{counted(tried, 'random start')}"
        )
    return found


def plane_contacts_near(
    truth: KinematicModel,
    plane: Plane,
    starts: ArrayLike,
    marker: ArrayLike | None = None,
    axis: str | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The contact with ``plane`` nearest each of the chain-joint values ``starts`` (M, J), as in
    :func:`plane_contacts` but with no retries: the values (M, J) and whether each is a contact
    within the joint limits (M,); rows that are not keep where the search stopped."""
    residual = _plane_residual(plane, marker, axis)
    values, converged = solve(truth, residual, truth.check_values(starts))
    values, inside = within_limits(truth, values)
    return values, converged & inside


def point_contacts_near(
    truth: KinematicModel, point: ArrayLike, starts: ArrayLike, marker: ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The touch of ``point`` (3,) [m] nearest each of the chain-joint values ``starts`` (M, J),
    with no retries: the values (M, J) and whether each is a touch within the joint limits
    (M,)."""
    residual = _point_residual(_vector(point, "point"), _marker(marker))
    values, converged = solve(truth, residual, truth.check_values(starts))
    values, inside = within_limits(truth, values)
    return values, converged & inside


def point_contacts(
    truth: KinematicModel,
    point: ArrayLike,
    n: int,
    rng: np.random.Generator,
    marker: ArrayLike | None = None,
) -> np.ndarray:
    """``n`` chain-joint value vectors (n, J) within the joint limits at which ``truth``'s tool
    point is at ``point`` (3,) [m] (to 1e-12 m), touched from orientations as different as the
    arm allows: the touches are picked from a pool of :data:`POOL_FACTOR` ``n`` contacts, each
    next the one whose approach axis (the tool's z) is farthest from those picked. When fewer than
    ``n`` differ by :data:`DISTINCT_DEG`, a pool twice as large is added; if still fewer, the rest
    are the farthest left (logged). Fewer than 3 distinct orientations is a
    :class:`ModcalError`."""
    point, n = _vector(point, "point"), _count(n, "contacts", least=3)
    residual = _point_residual(point, _marker(marker))
    pool, tried = gather(truth, residual, POOL_FACTOR * n, rng)
    if len(pool) < n:
        raise ModcalError(
            f"point {point.tolist()} m is out of reach of {truth.name}'s {truth.frames[0]}: "
            f"{len(pool)} of {counted(n, 'contact')} found within the joint limits from "
            f"{counted(tried, 'random start')}"
        )
    chosen, distinct = _spread(truth, pool, n)
    if distinct < n:  # a second, larger pool before settling for less spread
        pool = np.concatenate([pool, gather(truth, residual, 2 * POOL_FACTOR * n, rng)[0]])
        chosen, distinct = _spread(truth, pool, n)
    if distinct < 3:
        raise ModcalError(
            f"point {point.tolist()} m is reached by {truth.name}'s {truth.frames[0]} from "
            f"{counted(distinct, 'orientation')} differing by {DISTINCT_DEG:g} deg or more; a "
            "fixed point needs at least 3 (move it into the workspace)"
        )
    if distinct < n:
        log.warning(
            "point %s m: only %d of %d touches differ by %g deg or more in approach direction",
            point.tolist(),
            distinct,
            n,
            DISTINCT_DEG,
        )
    return pool[chosen]


def _spread(truth: KinematicModel, pool: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """``n`` rows of ``pool`` (P, J) picked farthest first by their approach axes, and how many of
    them differ by :data:`DISTINCT_DEG` or more."""
    chosen, separations = _farthest_first(truth.frame_placements(pool)[:, :3, APPROACH_AXIS], n)
    return chosen, 1 + int(np.sum(separations >= np.radians(DISTINCT_DEG)))


def _farthest_first(directions: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of ``n`` of the unit ``directions`` (P, 3), each next the farthest in angle from
    those before it, and each added one's angle to its nearest predecessor (n - 1,) [rad]."""
    cosines = np.clip(directions @ directions.T, -1.0, 1.0)
    chosen, separations = [0], []
    nearest = cosines[0].copy()  # cosine to the nearest chosen direction
    nearest[0] = np.inf
    while len(chosen) < n:
        pick = int(np.argmin(nearest))
        chosen.append(pick)
        separations.append(float(np.arccos(nearest[pick])))
        nearest = np.maximum(nearest, cosines[pick])
        nearest[chosen] = np.inf
    return np.array(chosen), np.array(separations)


def distance_pairs(
    truth: KinematicModel,
    n_pairs: int,
    length_m: float,
    rng: np.random.Generator,
    marker: ArrayLike | None = None,
) -> np.ndarray:
    """``2 n_pairs`` chain-joint value vectors (2 n_pairs, J) within the joint limits: rows 2i and
    2i + 1 put ``truth``'s tool point ``length_m`` [m] apart (to 1e-12 m), a
    ballbar. The first of each pair is random; the second is the contact nearest another random
    configuration on the sphere of that radius around the first's tool point (the first is drawn
    again after 4 failed starts). A :class:`ModcalError` when pairs are still missing after
    12 rounds."""
    n_pairs, marker = _count(n_pairs, "distance pairs"), _marker(marker)
    if isinstance(length_m, bool) or not (np.isfinite(length_m) and length_m > 0):
        raise InvalidValueError(f"distance {length_m!r} m; it must be a number > 0")
    firsts = random_configurations(truth, n_pairs, rng)
    seconds = np.empty_like(firsts)
    pending = np.arange(n_pairs)
    for attempt in range(MAX_ROUNDS):
        if not pending.size:
            break
        if attempt and attempt % 4 == 0:
            firsts[pending] = random_configurations(truth, pending.size, rng)
        centres = _tool_points(truth.frame_placements(firsts), marker)
        starts = random_configurations(truth, pending.size, rng)
        residual = _sphere_residual(centres, float(length_m), marker)
        values, converged = solve(truth, residual, starts, pending)
        values, inside = within_limits(truth, values)
        ok = converged & inside
        seconds[pending[ok]], pending = values[ok], pending[~ok]
    if pending.size:
        raise ModcalError(
            f"a distance of {length_m:g} m is out of reach of {truth.name}'s {truth.frames[0]}: "
            f"{n_pairs - pending.size} of {counted(n_pairs, 'pair')} found within the joint "
            f"limits after {MAX_ROUNDS} rounds of random starts"
        )
    pairs = np.empty((2 * n_pairs, truth.n_joints))
    pairs[0::2], pairs[1::2] = firsts, seconds
    return pairs


# -- targets -----------------------------------------------------------------------------------
def random_plane(
    truth: KinematicModel,
    rng: np.random.Generator,
    marker: ArrayLike | None = None,
    tilt_deg: float = 45.0,
) -> Plane:
    """A plane through the tool point of a random configuration, its normal drawn uniformly
    within ``tilt_deg`` of the tool's -z there (the plane faces the tool, as a table faces a tool
    pointing down; flush contacts with it take ``axis="-z"``)."""
    if not (np.isfinite(tilt_deg) and 0 <= tilt_deg <= 180):
        raise InvalidValueError(f"tilt {tilt_deg!r} deg; it must be between 0 and 180")
    pose = truth.frame_placements(random_configurations(truth, 1, rng))[0]
    facing = -pose[:3, APPROACH_AXIS]
    cos_tilt = rng.uniform(np.cos(np.radians(tilt_deg)), 1.0)
    turn = rng.uniform(0.0, 2 * np.pi)
    across = np.linalg.svd(facing[None, :])[2][1:]  # two unit vectors normal to ``facing``
    sideways = np.cos(turn) * across[0] + np.sin(turn) * across[1]
    normal = cos_tilt * facing + np.sqrt(1.0 - cos_tilt**2) * sideways
    return Plane.through(_tool_points(pose, _marker(marker)), normal)


def random_point(
    truth: KinematicModel, rng: np.random.Generator, marker: ArrayLike | None = None
) -> np.ndarray:
    """The tool point (3,) [m] of a random configuration, drawn among those of 32 random
    configurations that lie nearer than the median to their median point (inside the workspace,
    where the tool can come from many directions)."""
    points = _tool_points(
        truth.frame_placements(random_configurations(truth, 32, rng)), _marker(marker)
    )
    distance = np.linalg.norm(points - np.median(points, axis=0), axis=1)
    inner = np.flatnonzero(distance <= np.median(distance))
    return points[int(rng.choice(inner))]
