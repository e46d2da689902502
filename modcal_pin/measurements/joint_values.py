"""The chain joints' values of a data set, with mimic joints following their leaders.

A URDF ``<mimic joint="LEADER" multiplier="m" offset="o"/>`` joint is read by Pinocchio as a joint
of its own (its placement is calibrated like any other); its value is ``m * leader + o`` (rad or
m). Data need no column for it: a chain joint without a column of its own takes that value from
its leader's column (the leader may be off the chain). Random configurations set it from its
leader too (:func:`follow_leaders`), so simulated and planned poses move it as the robot would.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..exceptions import UnknownNameError
from ..robot.model import KinematicModel
from .measurement_set import MeasurementSet


def _chain_followers(model: KinematicModel) -> dict[str, tuple[str, float, float]]:
    """{chain joint: (leader, multiplier, offset)} for the chain joints that mimic another joint."""
    return {
        follower: (leader, m, o)
        for follower, leader, m, o in model.mimic
        if follower in model.joints
    }


def needed_columns(model: KinematicModel, available: Iterable[str]) -> tuple[list[str], list[str]]:
    """The columns the chain-joint values are read from, given the ``available`` column names: the
    chain joints that have a column (in chain order), then the leaders of those mimic joints that
    have none. A chain joint with neither is an :class:`UnknownNameError` naming the columns."""
    available = list(available)
    followers = {f: rule for f, rule in _chain_followers(model).items() if f not in available}
    own = [j for j in model.joints if j not in followers]
    missing = [j for j in own if j not in available]
    missing += [
        f"{f} (or its leader {leader})"
        for f, (leader, _, _) in followers.items()
        if leader not in available
    ]
    if missing:
        raise UnknownNameError(
            f"measurements lack the joint column(s) {missing}; the robot's chain needs "
            f"{list(model.joints)}; the data have {available}"
        )
    return own, [
        leader for leader in dict.fromkeys(r[0] for r in followers.values()) if leader not in own
    ]


def chain_values(model: KinematicModel, names: Iterable[str], values: np.ndarray) -> np.ndarray:
    """Chain-joint values (N, n_joints) from the columns ``names`` (C,) of ``values`` (N, C) (those
    of :func:`needed_columns`): each chain joint's own column, else
    ``multiplier * leader + offset``."""
    columns = dict(zip(names, np.asarray(values, dtype=float).T))
    rules = _chain_followers(model)
    out = np.empty((np.shape(values)[0], model.n_joints))
    for k, joint in enumerate(model.joints):
        if joint in columns:
            out[:, k] = columns[joint]
        else:
            leader, multiplier, offset = rules[joint]
            out[:, k] = multiplier * columns[leader] + offset
    return out


def data_values(model: KinematicModel, data: MeasurementSet) -> np.ndarray:
    """The chain-joint values (N, n_joints) of ``data`` (a MeasurementSet), the chain joints' own
    columns checked for plausible units; a mimic joint without a column follows its leader's."""
    if not _chain_followers(model):
        return data.values_for(model.joints, model.joint_kinds)
    own, leaders = needed_columns(model, data.joint_names)
    kinds = [kind for joint, kind in zip(model.joints, model.joint_kinds) if joint in own]
    return chain_values(model, own + leaders, data.values_for(own + leaders, kinds))


def follow_leaders(model: KinematicModel, values: np.ndarray) -> np.ndarray:
    """Chain-joint values (N, n_joints) with each mimic joint whose leader is a chain joint set to
    ``multiplier * leader + offset`` (a copy; mimic joints whose leader is off the chain keep
    theirs)."""
    values = np.array(values, dtype=float)
    for follower, (leader, multiplier, offset) in _chain_followers(model).items():
        if leader in model.joints:
            values[:, model.joints.index(follower)] = (
                multiplier * values[:, model.joints.index(leader)] + offset
            )
    return values
