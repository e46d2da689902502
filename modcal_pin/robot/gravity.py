"""Gravity torques of a robot at its measured configurations, the load that makes compliant joints
deflect (:mod:`modcal_pin.engine.compliance`).

The torque ``tau(q)`` that holds the robot still against gravity is Pinocchio's
``computeGeneralizedGravity`` of the model with its URDF inertias, gravity ``(0, 0, -9.81) m/s^2``
along the URDF root frame's -z. A payload is a point mass [kg] at ``com`` [m], given in the first
measured frame (the tool); its torque is linear in the mass, so rows may carry masses of their own
(a data set that mixes loads). Torques are N m for revolute joints and N for prismatic ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from .model import KinematicModel


@dataclass(frozen=True)
class Payload:
    """A point mass ``mass_kg`` [kg] at ``com_m`` (3,) [m] in the first measured frame."""

    mass_kg: float = 0.0
    com_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        mass = float(self.mass_kg)
        if not np.isfinite(mass) or mass < 0.0:
            raise InvalidValueError(f"payload mass {self.mass_kg!r} kg; it must be 0 or more")
        com = np.asarray(self.com_m, dtype=float).reshape(-1)
        if com.size != 3 or not np.all(np.isfinite(com)):
            raise InvalidValueError(
                f"payload centre of mass {self.com_m!r}; give 3 finite numbers x, y, z [m] in "
                "the measured frame"
            )
        object.__setattr__(self, "mass_kg", mass)
        object.__setattr__(self, "com_m", tuple(float(v) for v in com))


def compliant_joints(model: KinematicModel, names: Sequence[str] | str) -> tuple[str, ...]:
    """The chain joints named by ``names`` ("all", or joint names), in chain order; a name that is
    not a movable chain joint is an error naming the allowed ones."""
    if isinstance(names, str):
        names = model.joints if names == "all" else [n.strip() for n in names.split(",")]
    unknown = [n for n in names if n not in model.joints]
    if unknown or not names:
        raise UnknownNameError(
            f"compliance on joint(s) {list(unknown) or list(names)}: compliance needs movable "
            f"joints on the measured chain ('all', or some of {list(model.joints)})"
        )
    return tuple(j for j in model.joints if j in set(names))


class GravityLoad:
    """Gravity torques of the chain joints ``joints`` of ``model`` (nominal inertias), with a
    payload on the first measured frame."""

    def __init__(self, model: KinematicModel, joints: Sequence[str], payload: Payload | None):
        self.model, self.joints = model, tuple(joints)
        self.payload = payload or Payload()
        robot = model.pinocchio_model()
        self._robot = robot
        self._unit = _unit_payload(robot, model.frame_ids[0], self.payload.com_m)
        self._chain = dict(zip(model.joints, model.joint_ids))
        self._v = np.array([robot.joints[self._chain[j]].idx_v for j in self.joints], dtype=int)

    def _check_masses(self, payload_kg: float) -> None:
        """A compliant joint that moves no mass (no inertias, and no payload of ``payload_kg``
        on any row) is an error naming the links it moves."""
        robot = self._robot
        for joint in self.joints:
            subtree = list(robot.subtrees[self._chain[joint]])
            if sum(robot.inertias[i].mass for i in subtree) + payload_kg > 0.0:
                continue
            links = [
                f.name for f in robot.frames if f.type == pin.BODY and f.parentJoint in subtree
            ]
            raise ModcalError(
                f"compliance on joint {joint!r} needs the robot's inertias, but the links it moves "
                f"have no mass in the URDF: {links}; add their <inertial> elements, or carry a "
                "payload"
            )

    def torques(self, values: np.ndarray, payload_kg: np.ndarray | None = None) -> np.ndarray:
        """Gravity torques (N, len(joints)) [N m or N] at chain-joint ``values`` (N, n_joints),
        with the payload's mass, or each row's (``payload_kg`` (N,) [kg])."""
        Q = self.model.configurations(values)
        mass = np.full(len(Q), self.payload.mass_kg)
        if payload_kg is not None:
            mass = np.asarray(payload_kg, dtype=float).reshape(-1)
            if mass.shape != (len(Q),) or np.any(~np.isfinite(mass)) or np.any(mass < 0.0):
                raise InvalidValueError(
                    f"payload masses: {len(Q)} finite values of 0 kg or more needed, one per row"
                )
        self._check_masses(float(mass.max(initial=0.0)))
        robot, unit = self._robot, self._unit
        robot_data, unit_data = robot.createData(), unit.createData()
        out = np.empty((len(Q), len(self.joints)))
        for n, q in enumerate(Q):
            tau = pin.computeGeneralizedGravity(robot, robot_data, q)
            if mass[n] != 0.0:
                tau = tau + mass[n] * pin.computeGeneralizedGravity(unit, unit_data, q)
            out[n] = tau[self._v]
        return out


def _unit_payload(robot: pin.Model, frame_id: int, com: Sequence[float]) -> pin.Model:
    """``robot`` with no inertia but a 1 kg point mass at ``com`` in frame ``frame_id``."""
    unit = robot.copy()
    for i in range(len(unit.inertias)):
        unit.inertias[i] = pin.Inertia.Zero()
    frame = unit.frames[frame_id]
    at = frame.placement.act(np.asarray(com, dtype=float))
    unit.inertias[frame.parentJoint] = pin.Inertia(1.0, at, np.zeros((3, 3)))
    return unit
