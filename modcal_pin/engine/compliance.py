"""Joint compliance: each compliant joint i bends under its gravity torque,
``dq_i = -c_i tau_i(q)``, and the device measures the forward kinematics at ``q + dq``
(elasto-geometric calibration).

``tau`` is the torque that holds the robot against gravity at the measured (encoder) configuration
``q``, from the nominal inertias and the payload (:mod:`modcal_pin.robot.gravity`); it does not
depend on the fitted parameters, so the deflection is linear in the compliances ``c`` [rad/(N m),
m/N for prismatic joints] and its Jacobian column is the joint's own motion column times
``-tau_i``. Compliance blocks (:func:`~modcal_pin.engine.error_model.compliance_blocks`) hold
``c_i`` as their block "offset".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from ..exceptions import InvalidValueError, UnknownNameError
from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MeasurementSet
from ..robot.gravity import GravityLoad, Payload
from ..robot.model import KinematicModel
from .error_model import ErrorLayout

NO_TORQUE = 1e-9  # a joint whose torque spans less than this share of the largest has none


class Deflection:
    """The gravity deflections of the compliance blocks of ``layout`` at chain-joint ``values``
    (N, n_joints) of ``model``: the torques (N, n_compliances) [N m or N] are computed once, with
    ``payload`` and, when given, each row's payload mass ``payload_kg`` (N,) [kg]."""

    def __init__(
        self,
        model: KinematicModel,
        layout: ErrorLayout,
        values: np.ndarray,
        payload: Payload | None = None,
        payload_kg: np.ndarray | None = None,
    ):
        self.blocks = [k for k, b in enumerate(layout.blocks) if b.kind == "compliance"]
        self.joints = tuple(layout.blocks[k].name for k in self.blocks)
        self.columns = [model.joints.index(j) for j in self.joints]
        torques = (
            GravityLoad(model, self.joints, payload).torques(values, payload_kg)
            if self.blocks
            else np.zeros((len(values), 0))
        )
        # a torque that never changes (zero: a vertical axis; constant: a vertical prismatic
        # joint's weight) bends the joint by a constant its offset already holds: no compliance
        spread = np.ptp(torques, axis=0) if len(torques) else np.zeros(0)
        largest = np.abs(torques).max(initial=0.0)
        torques[:, spread <= NO_TORQUE * max(largest, 1.0)] = 0.0
        torques.setflags(write=False)
        self.torques = torques

    def __bool__(self) -> bool:
        return bool(self.blocks)

    def applied(self, values: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """``values`` (N, n_joints) deflected by the compliances held in ``offsets`` (per block)."""
        if not self.blocks:
            return values
        out = np.array(values, dtype=float)
        out[:, self.columns] -= self.torques * np.asarray(offsets)[self.blocks]
        return out

    def reference_torques(self) -> np.ndarray:
        """Per compliance block, the RMS torque over the rows [N m or N] (1 where it is zero): one
        unit of compliance over it is one radian (or metre) of deflection, the solver's metric."""
        rms = np.sqrt(np.mean(self.torques**2, axis=0)) if len(self.torques) else np.ones(0)
        return np.where(rms > 0.0, rms, 1.0)


@dataclass(frozen=True)
class JointCompliances:
    """Identified compliances {URDF joint: c} [rad/(N m), or m/N for a prismatic joint] and the
    frame a payload is given in (``payload_frame``: its centre of mass is in that frame's axes).
    Joints not listed do not bend."""

    values: Mapping[str, float]
    payload_frame: str

    def __post_init__(self) -> None:
        if not isinstance(self.values, Mapping):
            raise InvalidValueError(
                "compliances must be a mapping {joint: value}; got a "
                f"{type(self.values).__name__}"
            )
        checked = {}
        for joint, value in self.values.items():
            if not (isinstance(joint, str) and joint):
                raise InvalidValueError(f"compliance joint names must be strings; got {joint!r}")
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidValueError(f"compliance of joint {joint!r}: {value!r} is no number")
            if not np.isfinite(value):
                raise InvalidValueError(f"compliance of joint {joint!r} is {value}; give a number")
            checked[joint] = float(value)
        if not (isinstance(self.payload_frame, str) and self.payload_frame):
            raise InvalidValueError(
                f"compliance payload frame must be a frame name; got {self.payload_frame!r}"
            )
        object.__setattr__(self, "values", MappingProxyType(checked))

    def as_dict(self) -> dict:
        """``{payload_frame: FRAME, joints: {joint: c}}`` (SI), what :meth:`from_mapping` reads."""
        return {"payload_frame": self.payload_frame, "joints": dict(self.values)}

    @classmethod
    def from_mapping(cls, document: object, where: str) -> JointCompliances:
        """From ``{payload_frame: FRAME, joints: {joint: c}, ...}`` (other keys, such as a
        report's ``std``, are for the reader); errors name ``where``."""
        if not isinstance(document, dict) or not {"payload_frame", "joints"} <= set(document):
            raise InvalidValueError(
                f"{where}: compliances need the keys 'payload_frame' and 'joints' "
                "({joint: rad/(N m) or m/N})"
            )
        try:
            return cls(document["joints"], document["payload_frame"])
        except InvalidValueError as err:
            raise InvalidValueError(f"{where}: {err}") from None

    def deflected(
        self,
        model: KinematicModel,
        values: np.ndarray,
        payload: Payload | None = None,
        payload_kg: np.ndarray | None = None,
    ) -> np.ndarray:
        """Chain-joint ``values`` (N, n_joints) of ``model`` bent by gravity: ``q - c tau(q)`` on
        the compliant joints (``payload`` on :attr:`payload_frame`, or each row's mass
        ``payload_kg``)."""
        missing = [j for j in self.values if j not in model.joints]
        if missing:
            raise UnknownNameError(
                f"compliance of joint(s) {missing}, which the model's chain lacks "
                f"({list(model.joints)})"
            )
        joints = [j for j in model.joints if j in self.values]
        if not joints:
            return np.asarray(values, dtype=float)
        load = GravityLoad(_with_frame(model, self.payload_frame), joints, payload)
        out = np.array(values, dtype=float)
        columns = [model.joints.index(j) for j in joints]
        out[:, columns] -= load.torques(out, payload_kg) * [self.values[j] for j in joints]
        return out

    def deflected_data(
        self, model: KinematicModel, data: MeasurementSet, payload: Payload | None = None
    ) -> MeasurementSet:
        """``data`` with the joint readings replaced by where gravity bent the joints (so that a
        geometric model predicts what was measured); its ``payload_kg`` masses when it has them."""
        columnless = [j for j in self.values if j not in data.joint_names]
        if columnless:
            raise UnknownNameError(
                f"compliant joint(s) {columnless} have no column of their own in the data"
            )
        bent = self.deflected(model, data_values(model, data), payload, data.payload_kg)
        own = [k for k, j in enumerate(model.joints) if j in data.joint_names]
        return data.with_joint_values([model.joints[k] for k in own], bent[:, own])


def _with_frame(model: KinematicModel, frame: str) -> KinematicModel:
    """``model`` with ``frame``, one of its measured frames, first (where a payload is given)."""
    if frame not in model.frames:
        raise UnknownNameError(
            f"the compliances' payload frame {frame!r} is not a measured frame of the model "
            f"({list(model.frames)})"
        )
    if model.frames[0] == frame:
        return model
    return replace(model, frames=(frame, *(f for f in model.frames if f != frame)))
