"""Inverse kinematics of a tool onto a constraint, for simulated contacts: damped least squares
(Levenberg-Marquardt) on the constraint's residuals from many starts at once, within the joint
limits.

The kinematics is the model's own, :meth:`~modcal_pin.robot.model.KinematicModel.frame_placements`
(root frame, or the base frame of a model seen from one), and its Jacobian is the central difference
of it (step :data:`DIFFERENCE_STEP` rad or m): one code path for chains from the root and chains
between two frames of the robot, consistent with what is measured by construction. Steps are
minimum-norm, the null space left free, so that solutions keep the spread of their starts; a joint
at a stop is held there while the step would push it past. A solution counts when every residual is
below :data:`RESIDUAL_TOLERANCE` and it lies within the joint limits (revolute joints turned by
2 pi where that brings them inside).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..measurements.joint_values import follow_leaders
from ..measurements.probe import random_configurations, sampling_limits
from ..robot.model import KinematicModel

RESIDUAL_TOLERANCE = 1e-12  # m (distances) or rad (tilts): a contact is exact below it
DIFFERENCE_STEP = 1e-6  # rad or m: the central-difference step of the Jacobian
MAX_ITERATIONS = 60  # Levenberg-Marquardt iterations from one start
MAX_STEP = 0.5  # rad or m: the longest step in joint space of one iteration
MAX_ROUNDS = 12  # batches of random starts before a target counts as out of reach
EMPTY_ROUNDS = 3  # ... or this many batches without a single contact

# (poses (M, K, 4, 4) of the tool frame, rows (M,): which target each start aims at) -> (M, K, m)
Residual = Callable[[np.ndarray, np.ndarray], np.ndarray]


def evaluate(
    truth: KinematicModel, residual: Residual, values: np.ndarray, rows: np.ndarray
) -> np.ndarray:
    """Residuals (M, K, m) at chain-joint values (M, K, J), mimic joints following."""
    m, k, j = values.shape
    flat = follow_leaders(truth, values.reshape(m * k, j))
    return residual(truth.frame_placements(flat).reshape(m, k, 4, 4), rows)


def linearised(
    truth: KinematicModel, residual: Residual, values: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Residuals (M, m) at values (M, J) and their Jacobians (M, m, J) by central differences of
    the model's forward kinematics (a mimic joint's column is zero: it follows its leader's)."""
    n = values.shape[1]
    steps = DIFFERENCE_STEP * np.eye(n)
    around = np.concatenate(
        [values[:, None], values[:, None] + steps, values[:, None] - steps], axis=1
    )
    r = evaluate(truth, residual, around, rows)
    jacobian = (r[:, 1 : n + 1] - r[:, n + 1 :]) / (2 * DIFFERENCE_STEP)
    return r[:, 0], np.swapaxes(jacobian, 1, 2)


def solve(
    truth: KinematicModel, residual: Residual, starts: np.ndarray, rows: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Each start (M, J) moved by Levenberg-Marquardt onto a zero of ``residual`` (start i aims at
    target ``rows[i]``) within the joint limits (:func:`joint_box`: starts beyond them are first
    put on them, a joint at a stop is held there while the step would push it past, and steps are
    clipped to them): the values reached (M, J) and whether each converged (M,)."""
    lo, hi = joint_box(truth)
    x = follow_leaders(truth, np.clip(starts, lo, hi))
    rows = np.arange(len(x)) if rows is None else rows
    r, jacobian = linearised(truth, residual, x, rows)
    damping = np.full(len(x), 1e-3)
    for _ in range(MAX_ITERATIONS):
        active = np.flatnonzero((np.abs(r).max(axis=1) > RESIDUAL_TOLERANCE) & (damping < 1e9))
        if not active.size:
            break
        A, e, here = jacobian[active], r[active], x[active]
        step = damped_step(A, e, damping[active])
        blocked = ((here <= lo) & (step < 0)) | ((here >= hi) & (step > 0))  # at a stop: held
        if blocked.any():
            step = damped_step(A * ~blocked[:, None, :], e, damping[active])
        trial = follow_leaders(truth, np.clip(here + step, lo, hi))
        trial_r = evaluate(truth, residual, trial[:, None], rows[active])[:, 0]
        better = np.sum(trial_r**2, axis=1) < np.sum(e**2, axis=1)
        damping[active[~better]] *= 10.0
        accepted = active[better]
        if accepted.size:
            damping[accepted] = np.maximum(damping[accepted] / 10.0, 1e-12)
            x[accepted] = trial[better]
            r[accepted], jacobian[accepted] = linearised(
                truth, residual, x[accepted], rows[accepted]
            )
    return x, np.abs(r).max(axis=1) <= RESIDUAL_TOLERANCE


def damped_step(jacobian: np.ndarray, residual: np.ndarray, damping: np.ndarray) -> np.ndarray:
    """Minimum-norm damped least-squares steps (M, J) for Jacobians (M, m, J) and residuals (M, m),
    no longer than :data:`MAX_STEP`."""
    transposed = np.swapaxes(jacobian, 1, 2)
    gram = jacobian @ transposed + damping[:, None, None] * np.eye(residual.shape[1])
    step = -(transposed @ np.linalg.solve(gram, residual[..., None]))[..., 0]
    length = np.linalg.norm(step, axis=1, keepdims=True)
    return step * np.minimum(1.0, MAX_STEP / np.maximum(length, 1e-300))


def joint_box(truth: KinematicModel) -> tuple[np.ndarray, np.ndarray]:
    """The ranges (J,) steps are clipped to: those random configurations are drawn in (the joint
    limits where they are real stops), unbounded for continuous joints (they wrap)."""
    lo, hi = sampling_limits(truth)
    continuous = np.array(truth.joint_kinds) == "continuous"
    return np.where(continuous, -np.inf, lo), np.where(continuous, np.inf, hi)


def within_limits(truth: KinematicModel, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values (M, J) with revolute and continuous joints turned by whole turns into their ranges
    where that fits (not mimic joints: their partner would move), and whether each row lies within
    the ranges random configurations are drawn in (the joint limits where they are real stops)."""
    lo, hi = sampling_limits(truth)
    mimic = {name for follower, leader, _, _ in truth.mimic for name in (follower, leader)}
    values = values.copy()
    for k, (name, kind) in enumerate(zip(truth.joints, truth.joint_kinds)):
        if kind == "prismatic" or name in mimic:
            continue
        turned = values[:, k] + 2 * np.pi * np.ceil((lo[k] - values[:, k]) / (2 * np.pi))
        values[:, k] = np.where(turned <= hi[k], turned, values[:, k])
    return values, np.all((values >= lo) & (values <= hi), axis=1)


def gather(
    truth: KinematicModel, residual: Residual, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, int]:
    """Up to ``n`` contacts (k, J) from batches of random starts (at most :data:`MAX_ROUNDS`, or
    :data:`EMPTY_ROUNDS` when none gives one), and the number of starts tried."""
    found, tried = np.empty((0, truth.n_joints)), 0
    for attempt in range(MAX_ROUNDS):
        if len(found) >= n or (attempt >= EMPTY_ROUNDS and not len(found)):
            break
        missing = n - len(found)
        starts = random_configurations(truth, missing + missing // 4 + 2, rng)
        values, converged = solve(truth, residual, starts)
        values, inside = within_limits(truth, values)
        found, tried = np.concatenate([found, values[converged & inside]]), tried + len(starts)
    return found[:n], tried
