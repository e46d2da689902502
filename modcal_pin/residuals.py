"""Predicted measurements, residuals and their Jacobians with respect to the error blocks.

The prediction of a row is what the device measures, ``T_pred = T_device_base T_base_frame(q)
T_frame_marker`` (:class:`~modcal_pin.registration.Registration`). Residuals (SI):
* pose, ``frame="local"``: ``log6(T_pred^-1 T_meas)`` in the marker frame;
* pose, ``frame="world"``: ``log6(T_meas T_pred^-1)`` in the device frame (the paper's eq. 30);
* position: ``p_meas - p_pred`` in the device frame.

The Jacobian ``J`` (N, k, n_params) is that of the prediction: a parameter step ``dx`` moves the
prediction by ``T_pred Exp(J dx)`` (local) or ``Exp(J dx) T_pred`` (world), so the linearised
least-squares problem is ``J dx ~ r``. Each block's columns are ``Ad(T_pred^-1 W_b)`` (local) or
``Ad(W_b)`` (world), where ``W_b`` is the device-frame pose of the frame the block error
multiplies; for a joint block that is ``T_device_base T_{0,i-1} T_{i-1,i}(0)``, the paper's
adjoint form. ``jacobian="regressor"`` takes the joint blocks from Pinocchio's
``computeFrameKinematicRegressor`` instead; both agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .error_model import ErrorGeometry
from .exceptions import InvalidValueError
from .measurements import MEASURES, MeasurementSet
from .model import KinematicModel
from .registration import Registration
from .spatial import adjoint, joint_motion, log6_many, project_to_se3, relative

FRAMES = ("local", "world")
JACOBIANS = ("regressor", "adjoint")


@dataclass(frozen=True)
class Linearization:
    """Residuals (N, k) and, when asked for, the Jacobian (N, k, n_params) at one model."""

    residuals: np.ndarray
    jacobian: np.ndarray | None
    predicted: np.ndarray


class Linearizer:
    """Evaluates residuals and Jacobians of one data set for models sharing one error geometry.

    ``measure``: "pose" or "position"; ``frame``: "local" or "world" (pose residual frame);
    ``jacobian``: "regressor" (Pinocchio) or "adjoint" (the paper's eq. 30).
    """

    def __init__(self, geometry: ErrorGeometry, data: MeasurementSet, measure: str = "pose",
                 frame: str = "local", jacobian: str = "regressor"):
        for value, allowed, what in ((measure, MEASURES, "measure"), (frame, FRAMES, "residual frame"),
                                     (jacobian, JACOBIANS, "jacobian")):
            if value not in allowed:
                raise InvalidValueError(f"{what} {value!r}; allowed: {allowed}")
        model = geometry.model
        self.geometry, self.measure, self.frame, self.jacobian_form = geometry, measure, frame, jacobian
        data = data.as_measure(measure)
        self.values = data.values_for(model.joints, model.joint_kinds)
        self.Q = model.configurations(self.values)
        self.frame_index = data.frame_index_for(model.frames)
        self.keys, self.point_index = data.point_keys(model.frames)
        self.measured = data.transforms if measure == "pose" else data.positions
        self.rows = len(data)
        self.k = 6 if measure == "pose" else 3
        layout = geometry.layout
        # rows[b]: the rows block b moves
        ancestors = [geometry.structure.ancestors(fid) for fid in model.frame_ids]
        row_ancestors = [ancestors[i] for i in self.frame_index]
        marker_rows = {key: self.point_index == k for k, key in enumerate(self.keys)}
        unknown = [b.name for b in layout.blocks if b.kind == "marker" and b.name not in marker_rows]
        if unknown:
            raise InvalidValueError(f"marker block(s) {unknown} name no measured point of the data; "
                                    f"the data measure {list(self.keys)}")
        self.block_rows = [marker_rows[b.name] if b.kind == "marker" else
                           np.ones(self.rows, bool) if b.kind == "base" else
                           np.array([bf in anc for anc in row_ancestors], dtype=bool)
                           for b, bf in zip(layout.blocks, geometry.block_frames)]
        self.value_column = {j: model.joint_ids.index(j) for j in geometry.block_joint_ids if j}
        self.fixed_frames = [bf for b, bf in zip(layout.blocks, geometry.block_frames) if b.kind == "fixed"]
        self.block_joints = [j for j, b in zip(geometry.block_joint_ids, layout.blocks) if b.kind == "joint"]
        if model.nq == 0 or not self.rows:
            raise InvalidValueError("nothing to evaluate: the model has no joints or the data no rows")

    def evaluate(self, model: KinematicModel, offsets: np.ndarray, registration: Registration | None = None,
                 with_jacobian: bool = True) -> Linearization:
        """Residuals (and Jacobian) at ``model`` built by the geometry with joint ``offsets`` (per
        block), seen through ``registration`` (keys in this data's point order; None: identity)."""
        registration = registration or Registration.identity(self.keys)
        if registration.keys != self.keys:
            raise InvalidValueError(f"registration markers {list(registration.keys)} are not the data's "
                                    f"measured points {list(self.keys)}")
        fids = [model.frame_ids[i] for i in self.frame_index]
        if model.rigid:
            oMg, reg, oMi, oMc = self._poses_pinocchio(model, fids, with_jacobian)
        else:
            oMg, reg, oMi, oMc = self._poses_products(model, fids)
        predicted = registration.predict(oMg, self.point_index)
        residuals = self._residuals(predicted, model.rigid)
        jac = self._jacobian(predicted, registration, reg, oMi, oMc, offsets) if with_jacobian else None
        return Linearization(residuals, jac, predicted)

    def _poses_pinocchio(self, model: KinematicModel, fids, with_jacobian: bool):
        """Per-row Pinocchio FK: measured-frame poses, and what the Jacobian needs."""
        use_regressor = with_jacobian and self.jacobian_form == "regressor"
        oMg, reg, oMi, oMc = model.frame_kinematics(
            self.values, fids, regressor_joints=self.block_joints if use_regressor else None,
            joint_ids=self.block_joints if with_jacobian and not use_regressor else (),
            other_frames=self.fixed_frames if with_jacobian else ())
        return oMg, reg, oMi, oMc

    def _poses_products(self, model: KinematicModel, fids):
        """Vectorised plain matrix products (eq. 5) for non-rigid models; the adjoint form only."""
        if self.jacobian_form != "adjoint":
            raise InvalidValueError("a first-order (non-rigid) model needs the adjoint Jacobian (jacobian='adjoint'); "
                                    "Pinocchio's regressor assumes rigid placements")
        s = model.structure
        oMi_all, oMg = model.product_poses(self.values, fids)
        oMi = oMi_all[:, self.block_joints] if self.block_joints else np.empty((self.rows, 0, 4, 4))
        oMc = np.stack([oMi_all[:, s.frame_parent_joint[c]] @ s.frame_placements[c] for c in self.fixed_frames],
                       axis=1) if self.fixed_frames else np.empty((self.rows, 0, 4, 4))
        return oMg, None, oMi, oMc

    def _residuals(self, oMg: np.ndarray, rigid: bool) -> np.ndarray:
        if self.measure == "position":
            return self.measured - oMg[:, :3, 3]
        E = relative(oMg, self.measured) if self.frame == "local" else \
            np.linalg.solve(np.swapaxes(oMg, 1, 2), np.swapaxes(self.measured, 1, 2)).swapaxes(1, 2)
        return log6_many(E if rigid else project_to_se3(E))   # first-order models are not rigid

    def _jacobian(self, predicted, registration, reg, oMi, oMc, offsets) -> np.ndarray:
        geometry, layout = self.geometry, self.geometry.layout
        N = self.rows
        world = self.frame == "world" and self.measure == "pose"
        G = registration.base
        marker_inv = np.linalg.inv(registration.markers)[self.point_index]
        # T_pred^-1 T_device_base = T_frame_marker^-1 T_base_frame^-1, per row
        to_local = np.linalg.inv(predicted) @ G
        joint_slot = {j: a for a, j in enumerate(self.block_joints)}
        fixed_slot = {c: a for a, c in enumerate(self.fixed_frames)}

        def columns(W):  # block frame at base-frame pose W -> Ad(G W) (world) or Ad(T_pred^-1 G W) (local)
            return adjoint(G @ W) if world else adjoint(to_local @ W)

        oMi = np.empty((N, 0, 4, 4)) if oMi is None else oMi
        oMc = np.empty((N, 0, 4, 4)) if oMc is None else oMc

        if reg is not None and not np.allclose(registration.markers, np.eye(4), rtol=0.0, atol=0.0):
            reg = adjoint(marker_inv) @ reg   # the regressor in the marker frame
        ad_predicted = adjoint(predicted) if world else None
        J6 = np.zeros((N, 6, layout.size))
        for k, (b, sl) in enumerate(zip(layout.blocks, layout.slices)):
            rows = self.block_rows[k]
            if not np.any(rows):
                continue
            S = geometry.block_twists[k]
            if b.kind == "joint":
                j = geometry.block_joint_ids[k]
                if reg is not None:
                    a = joint_slot[j]
                    J = reg[:, :, 6 * a:6 * a + 6]
                    if offsets[k] != 0.0:
                        J = J @ adjoint(joint_motion(S, np.array(-offsets[k])))
                    if ad_predicted is not None:
                        J = ad_predicted @ J
                else:
                    t = self.values[:, self.value_column[j]] + offsets[k]
                    J = columns(oMi[:, joint_slot[j]] @ joint_motion(S, -t))
            elif b.kind == "fixed":
                J = columns(oMc[:, fixed_slot[geometry.block_frames[k]]])
            elif b.kind == "base":
                J = adjoint(np.broadcast_to(G, (N, 4, 4))) if world else adjoint(to_local)
            else:   # marker: right-multiplied on the prediction itself
                J = ad_predicted if ad_predicted is not None else np.broadcast_to(np.eye(6), (N, 6, 6))
            if not rows.all():
                J = J * rows[:, None, None]
            width = 3 if b.translation_only else 6
            J6[:, :, sl.start:sl.start + width] = J[:, :, :width]
            if b.offset:
                J6[:, :, sl.start + 6] = J @ S
        if self.measure == "position":
            return predicted[:, :3, :3] @ J6[:, :3, :]
        return J6
