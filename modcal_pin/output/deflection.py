"""A calibration's joint compliances for a controller or planner: where gravity bends a
configuration of the user's own Pinocchio model.

A calibration with compliances (``modcal calibrate --compliance``) writes the unloaded geometry
into the URDF; the arm reaches a commanded (encoder) configuration ``q`` and then sags to
``q + dq``, ``dq_i = -c_i tau_i(q)`` on each compliant joint (``tau``: the gravity torque of the
model's inertias and the payload). :meth:`Deflector.deflected` gives ``q + dq``: forward
kinematics there is where the tool really is; a planner that wants the tool at a pose solves its
IK on the deflected model and commands the encoder values that sag onto it.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..engine.compliance import JointCompliances
from ..exceptions import InvalidValueError, ModcalError
from ..robot.gravity import Payload
from ..robot.loading import from_pinocchio
from .calibration import Calibration, as_calibration

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["Deflector", "deflector"]


class Deflector:
    """Gravity deflection of the compliant joints of ``pin_model`` (its inertias, gravity along its
    root frame's -z) with the ``compliance`` of a calibration."""

    def __init__(self, pin_model: pin.Model, compliance: JointCompliances):
        if not isinstance(pin_model, pin.Model):
            raise InvalidValueError(
                f"a deflector needs a pinocchio.Model; got a {type(pin_model).__name__}"
            )
        if not pin_model.existFrame(compliance.payload_frame):
            raise ModcalError(
                f"the model has no frame {compliance.payload_frame!r}, the frame the "
                "calibration's payload is given in"
            )
        self.compliance = compliance
        self.model = from_pinocchio(pin_model, [compliance.payload_frame])
        off_chain = [j for j in compliance.values if j not in self.model.joints]
        if off_chain:
            raise ModcalError(
                f"compliant joint(s) {off_chain} are not on the chain of the payload frame "
                f"{compliance.payload_frame!r} in this model"
            )
        chain = self.model.pinocchio_model()
        self._slots = [
            (k, chain.joints[j].idx_q, kind)
            for k, (name, j, kind) in enumerate(
                zip(self.model.joints, self.model.joint_ids, self.model.joint_kinds)
            )
            if name in compliance.values
        ]

    def deflected(self, q: ArrayLike, payload: Payload | None = None) -> np.ndarray:
        """``q + dq``: the Pinocchio configuration(s) (nq,) or (N, nq) where gravity bends the
        commanded ``q`` to, with ``payload`` (a point mass on the payload frame; None: none)."""
        Q = self.model.check_configurations(q)
        values = self.compliance.deflected(self.model, self.model.chain_values(Q), payload)
        out = Q.copy()
        for k, iq, kind in self._slots:
            if kind == "continuous":
                out[:, iq], out[:, iq + 1] = np.cos(values[:, k]), np.sin(values[:, k])
            else:
                out[:, iq] = values[:, k]
        return out[0] if np.ndim(q) == 1 else out


def deflector(pin_model: pin.Model, calibration: Calibration | str | os.PathLike) -> Deflector:
    """The :class:`Deflector` of ``calibration`` (a :class:`Calibration` or the path of a report or
    overlay) on ``pin_model`` (e.g. :func:`~modcal_pin.apply_calibration`'s model). A calibration
    without compliances is an error saying so."""
    calibration = as_calibration(calibration, "deflector")
    if calibration.compliance is None:
        raise ModcalError(
            "this calibration has no joint compliances (calibrate with --compliance to identify "
            "them)"
        )
    return Deflector(pin_model, calibration.compliance)
