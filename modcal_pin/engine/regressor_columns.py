"""A joint block's Jacobian columns from Pinocchio's frame kinematic regressor
(``jacobian="regressor"``), the alternative to the adjoint form of
:mod:`modcal_pin.engine.residuals`; both agree."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from ..robot.kinematics import Poses
from ..robot.model import KinematicModel
from ..robot.spatial import adjoint, joint_motion, rigid_inverse
from .registration import Registration

Columns = Callable[[int, float, np.ndarray, int], np.ndarray]


class RowsOfData(Protocol):
    """What of a data set's linearizer the regressor's columns need."""

    jacobian_form: str
    measure: str
    frame: str
    frame_index: np.ndarray  # (N,) per row: its measured frame
    point_index: np.ndarray  # (N,) per row: its measured point
    block_joints: list[int]  # the joint indices of the joint blocks


def regressor_columns(
    lin: RowsOfData,
    model: KinematicModel,
    registration: Registration,
    predicted: Poses,
    at: tuple[np.ndarray, slice],
) -> Columns | None:
    """With ``jacobian="regressor"``: a function giving a joint block's columns (6, k, len) from
    Pinocchio's regressor (joint slot, the block's offset, its twist, the columns wanted) at
    ``at``: the joint values and the slice of the rows of ``lin``'s data; None otherwise."""
    if lin.jacobian_form != "regressor":
        return None
    values, rows = at
    fids = np.asarray(model.frame_ids)[lin.frame_index[rows]]
    reg = model.frame_regressors(values, fids, lin.block_joints)  # in each row's frame
    if not np.allclose(registration.markers, np.eye(4), rtol=0.0, atol=0.0):
        reg = (
            adjoint(rigid_inverse(registration.markers)[lin.point_index[rows]]) @ reg
        )  # in the marker frame
    T_pred = predicted.homogeneous()

    def columns(a: int, offset: float, S: np.ndarray, width: int) -> np.ndarray:
        J = reg[:, :, 6 * a : 6 * a + 6]
        if offset != 0.0:  # Pinocchio's placement holds the offset factor Exp(s dq)
            J = J @ adjoint(joint_motion(S, np.array(-offset)))
        if lin.measure == "position":
            J = T_pred[:, :3, :3] @ J[:, :3]
        elif lin.frame == "world":
            J = adjoint(T_pred) @ J
        return J.transpose(2, 1, 0)[:width]

    return columns
