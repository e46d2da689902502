"""Candidate configurations for a pose selection: random, within the joint limits and the user's
constraints (joint sub-ranges, a workspace box the measured frames must stay in) and clear of the
robot itself."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import InvalidValueError, UnknownNameError
from ..measurements.joint_values import follow_leaders
from ..measurements.probe import sampling_limits
from ..robot.collisions import SelfCollisions
from ..robot.model import KinematicModel

log = logging.getLogger(__name__)

MAX_DRAWS_PER_CANDIDATE = 200


@dataclass(frozen=True)
class Workspace:
    """Where the robot may be measured. ``joint_ranges`` {chain joint: (low, high)} [rad, m] narrows
    joints within their limits; ``box`` (xmin, xmax, ymin, ymax, zmin, zmax) [m], in the robot's
    root frame, must contain the origin of every measured frame."""

    joint_ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    box: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.box is not None:
            box = tuple(float(v) for v in self.box)
            if (
                len(box) != 6
                or not all(np.isfinite(box))
                or any(box[2 * i] >= box[2 * i + 1] for i in range(3))
            ):
                raise InvalidValueError(
                    f"workspace box {self.box!r}; give XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX in m, "
                    "each minimum below its maximum"
                )
            object.__setattr__(self, "box", box)

    def limits(self, model: KinematicModel) -> tuple[np.ndarray, np.ndarray]:
        """The joint ranges [rad, m] to draw from:
        :func:`~modcal_pin.measurements.probe.sampling_limits` (the joint limits where they are real
        stops; +-pi or +-1 m for a joint without) replaced by ``joint_ranges`` where given, which
        must lie within the joint's real limits."""
        lo, hi = model.joint_limits()
        limited = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
        draw_lo, draw_hi = sampling_limits(model)
        for name, bounds in self.joint_ranges.items():
            if name not in model.joints:
                raise UnknownNameError(
                    f"joint range for {name!r}: not a chain joint; chain joints: "
                    f"{list(model.joints)}"
                )
            k = model.joints.index(name)
            low, high = (float(v) for v in bounds)
            if not (np.isfinite(low) and np.isfinite(high) and low < high):
                raise InvalidValueError(
                    f"joint range {name}={low:g}:{high:g}; give LOW:HIGH with LOW < HIGH"
                )
            if limited[k] and (low < lo[k] - 1e-12 or high > hi[k] + 1e-12):
                raise InvalidValueError(
                    f"joint range {name}={low:g}:{high:g} leaves the joint's limits "
                    f"[{lo[k]:.6g}, {hi[k]:.6g}]"
                )
            draw_lo[k], draw_hi[k] = low, high
        return draw_lo, draw_hi

    def contains(self, model: KinematicModel, values: np.ndarray) -> np.ndarray:
        """Which configurations (N, J) put every measured frame inside the box (N,) bool."""
        inside = np.ones(len(values), bool)
        if self.box is None:
            return inside
        low, high = np.array(self.box[0::2]), np.array(self.box[1::2])
        for k in range(len(model.frames)):
            p = model.frame_placements(values, k)[:, :3, 3]
            inside &= np.all((p >= low) & (p <= high), axis=1)
        return inside


def draw_candidates(
    model: KinematicModel,
    n: int,
    rng: np.random.Generator,
    workspace: Workspace | None = None,
    collisions: SelfCollisions | None = None,
) -> np.ndarray:
    """``n`` chain-joint value vectors (n, J) drawn uniformly in the workspace's joint ranges and
    kept when the measured frames lie in its box and, with ``collisions``, when the robot is clear
    of itself (:meth:`~modcal_pin.robot.collisions.SelfCollisions.colliding`)."""
    workspace = workspace or Workspace()
    lo, hi = workspace.limits(model)
    if workspace.box is None and collisions is None:
        return follow_leaders(model, rng.uniform(lo, hi, size=(int(n), model.n_joints)))
    kept: list[np.ndarray] = []
    drawn = outside = colliding = found = 0
    while found < n and drawn < MAX_DRAWS_PER_CANDIDATE * n:
        size = _batch_size(n, found, drawn)
        batch = follow_leaders(model, rng.uniform(lo, hi, size=(size, model.n_joints)))
        drawn += len(batch)
        inside = workspace.contains(model, batch)
        outside += int(np.sum(~inside))
        batch = batch[inside]
        if collisions is not None:
            clear = ~collisions.colliding(batch)
            colliding += int(np.sum(~clear))
            batch = batch[clear]
        kept.append(batch)
        found += len(batch)
    if collisions is not None:
        log.info(
            "%d of %d random configurations (inside the workspace) collide with the robot itself",
            colliding,
            drawn - outside,
        )
    if found < n:
        raise InvalidValueError(_too_few(model, workspace, (found, drawn, outside, colliding), n))
    return np.concatenate(kept)[:n]


def _batch_size(n: int, found: int, drawn: int) -> int:
    """How many to draw next for ``n`` when ``found`` of ``drawn`` were kept: what the share kept
    so far says is missing, and a fifth more (at least 256)."""
    share = found / drawn if found else (1.0 / MAX_DRAWS_PER_CANDIDATE if drawn else 1.0)
    size = max(256, int(np.ceil(1.2 * (n - found) / share)))
    return min(size, max(256, MAX_DRAWS_PER_CANDIDATE * n - drawn))


def _too_few(
    model: KinematicModel, workspace: Workspace, counts: tuple[int, int, int, int], n: int
) -> str:
    """Why too few configurations were found: ``counts`` (found, drawn, outside the box,
    self-colliding)."""
    found, drawn, outside, colliding = counts
    why = []
    if workspace.box is not None:
        why.append(
            f"{outside} put {', '.join(model.frames)} outside the workspace box "
            f"{list(workspace.box)} (m, root frame)"
        )
    if colliding:
        why.append(f"{colliding} collide with the robot itself")
    return (
        f"only {found} of {drawn} random configurations are usable ({'; '.join(why)}); "
        f"{n} candidates are needed: widen the box or the joint ranges, or lower the clearance"
    )
