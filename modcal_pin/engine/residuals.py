"""Predicted measurements, residuals and their Jacobians with respect to the error blocks.

The prediction of a row is what the device measures, ``T_pred = T_device_base T_base_frame(q)
T_frame_marker`` (:class:`~modcal_pin.engine.registration.Registration`). Residuals (SI):
* pose, ``frame="local"``: ``log6(T_pred^-1 T_meas)`` in the marker frame;
* pose, ``frame="world"``: ``log6(T_meas T_pred^-1)`` in the device frame (the paper's eq. 30);
* position: ``p_meas - p_pred`` in the device frame.

The Jacobian ``J`` (N, k, n_params) is that of the prediction: a parameter step ``dx`` moves the
prediction by ``T_pred Exp(J dx)`` (local) or ``Exp(J dx) T_pred`` (world), so the linearised
least-squares problem is ``J dx ~ r``. Each block's columns are ``Ad(T_pred^-1 W_b)`` (local) or
``Ad(W_b)`` (world), where ``W_b`` is the device-frame pose of the frame the block error
multiplies; for a joint block that is ``T_device_base T_{0,i-1} T_{i-1,i}(0)``, the paper's
adjoint form. ``jacobian="regressor"`` takes the joint blocks from Pinocchio's
``computeFrameKinematicRegressor`` instead (row by row); both agree. With compliance blocks
(:mod:`modcal_pin.engine.compliance`) every row is predicted at its deflected joint values, and a
compliance's column is its joint's motion column times ``-tau`` of the row.

Predictions and the poses ``W_b`` come from forward kinematics of a block of rows at a time as
stacked arrays (:meth:`KinematicModel.kinematics`); a Jacobian is made a block of rows at a time
too (:meth:`Linearizer.jacobian`), so no caller needs to hold all of it.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidValueError
from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MEASURES, MeasurementSet
from ..robot.kinematics import Poses, row_blocks
from ..robot.model import KinematicModel
from ..robot.spatial import FEW, joint_motion, log6_components, log6_many, project_to_se3, relative
from .compliance import Deflection
from .error_geometry import ErrorGeometry
from .registration import Registration
from .regressor_columns import Columns, regressor_columns

FRAMES = ("local", "world")
JACOBIANS = ("regressor", "adjoint")


@dataclass(frozen=True, eq=False, repr=False)
class Linearization:
    """Residuals (N, k) and, when asked for, the Jacobian (N, k, n_params) at one model; ``poses``:
    the forward kinematics of each block of rows, ``(rows, poses)``, kept for
    :meth:`Linearizer.jacobian`."""

    residuals: np.ndarray
    jacobian: np.ndarray | None
    predicted: np.ndarray
    poses: tuple = ()


@dataclass(frozen=True, eq=False, repr=False)
class _JacobianPoint:
    """What every block's columns of one Jacobian need: the prediction (device frame), the
    base-frame poses of the joints and fixed frames the blocks multiply, the prediction's inverse
    (local pose residuals; else None), the device frame ``T_device_base`` and the regressor's
    column function (None for the adjoint form)."""

    predicted: Poses
    joints: list
    others: list
    to_local: Poses | None
    base: np.ndarray
    regressor: Columns | None


class Linearizer:
    """Evaluates residuals and Jacobians of one data set for models sharing one error geometry.

    ``measure``: "pose" or "position"; ``frame``: "local" or "world" (pose residual frame);
    ``jacobian``: "regressor" (Pinocchio) or "adjoint" (the paper's eq. 30); ``deflection``: the
    gravity deflections of the layout's compliance blocks at the data's rows (None: none).
    """

    def __init__(
        self,
        geometry: ErrorGeometry,
        data: MeasurementSet,
        measure: str = "pose",
        frame: str = "local",
        jacobian: str = "regressor",
        deflection: Deflection | None = None,
    ):
        for value, allowed, what in (
            (measure, MEASURES, "measure"),
            (frame, FRAMES, "residual frame"),
            (jacobian, JACOBIANS, "jacobian"),
        ):
            if value not in allowed:
                raise InvalidValueError(f"{what} {value!r}; allowed: {allowed}")
        model = geometry.model
        if model.base is not None and jacobian == "regressor":
            raise InvalidValueError(
                f"the model is seen from its frame {model.base!r}: its Jacobian needs "
                "jacobian='adjoint' (Pinocchio's regressor is of a frame in the root's)"
            )
        self.geometry, self.measure, self.frame = geometry, measure, frame
        self.jacobian_form = jacobian
        data = data.as_measure(measure)
        self.values = data_values(model, data)
        self._sin, self._cos = np.sin(self.values), np.cos(self.values)
        self.deflection = deflection
        self.frame_index = data.frame_index_for(model.frames)
        self.keys, self.point_index = data.point_keys(model.frames)
        self.measured = data.transforms if measure == "pose" else data.positions
        self._measured = Poses.of(self.measured) if measure == "pose" else None
        self.rows = len(data)
        self.k = 6 if measure == "pose" else 3
        self.aligned = False  # local pose Jacobians rotated by the predictions (aligned_view)
        self.block_rows = self._rows_moved(geometry)
        layout = geometry.layout
        # the fixed blocks' frames that move a row (only those are on the measured frames' chains)
        self.moved_fixed_frames = [
            bf
            for k, (b, bf) in enumerate(zip(layout.blocks, geometry.block_frames))
            if b.kind == "fixed" and self.block_rows[k].any()
        ]
        self.block_joints = list(
            dict.fromkeys(
                j
                for j, b in zip(geometry.block_joint_ids, layout.blocks)
                if b.kind in ("joint", "compliance")
            )
        )
        if any(b.kind == "compliance" for b in layout.blocks) and not deflection:
            raise InvalidValueError(
                "the layout has compliance blocks: give the gravity deflection of the data's rows"
            )
        if model.nq == 0 or not self.rows:
            raise InvalidValueError(
                "nothing to evaluate: the model has no joints or the data no rows"
            )

    def aligned_view(self) -> Linearizer:
        """This linearizer with its local pose Jacobians aligned with the device frame at the
        marker: each row's ``blockdiag(R, R) J``, ``R`` its prediction's rotation, the Jacobian of
        the residuals rotated alike (:meth:`aligned_residuals`). With one weight per row on the
        translation axes and one on the rotation axes the normal equations are the same, and a
        block's columns are ``Ad`` of its pose shifted by the prediction's position, without a
        product with the prediction's inverse."""
        if (self.measure, self.frame, self.jacobian_form) != ("pose", "local", "adjoint"):
            raise InvalidValueError("internal: only local pose residuals' adjoint form aligns")
        view = copy.copy(self)
        view.aligned = True
        return view

    def aligned_residuals(self, lin: Linearization) -> np.ndarray:
        """The residuals (N, 6) of ``lin`` rotated by their predictions' rotations."""
        R, r = lin.predicted[:, :3, :3], lin.residuals
        return np.concatenate(
            [np.einsum("nij,nj->ni", R, r[:, :3]), np.einsum("nij,nj->ni", R, r[:, 3:])], axis=1
        )

    def _rows_moved(self, geometry: ErrorGeometry) -> list[np.ndarray]:
        """Per block, the data rows it moves and how (1: with the prediction, -1: against it, 0:
        not): a marker's own rows, every row for the base, else the rows whose measured frame has
        the block's frame among its ancestors (1), or, for a model seen from a base frame, the
        rows whose base has it and their measured frame does not (-1: it moves the base)."""
        model, layout = geometry.model, geometry.layout
        ancestors = [geometry.structure.ancestors(fid) for fid in model.frame_ids]
        seen = set() if model.base_id is None else geometry.structure.ancestors(model.base_id)
        marker_rows = {key: self.point_index == k for k, key in enumerate(self.keys)}
        unknown = [
            b.name for b in layout.blocks if b.kind == "marker" and b.name not in marker_rows
        ]
        if unknown:
            raise InvalidValueError(
                f"marker block(s) {unknown} name no measured point of the data; "
                f"the data measure {list(self.keys)}"
            )
        return [
            marker_rows[b.name].astype(float)
            if b.kind == "marker"
            else np.ones(self.rows)
            if b.kind == "base"
            else np.array([(bf in anc) - (bf in seen) for anc in ancestors], float)[
                self.frame_index
            ]
            for b, bf in zip(layout.blocks, geometry.block_frames)
        ]

    def evaluate(
        self,
        model: KinematicModel,
        offsets: np.ndarray,
        registration: Registration | None = None,
        with_jacobian: bool = True,
    ) -> Linearization:
        """Residuals (and Jacobian) at ``model`` built by the geometry with joint ``offsets`` (per
        block), seen through ``registration`` (keys in this data's point order; None: identity)."""
        registration = self._registration(registration)
        residuals, predicted = np.empty((self.rows, self.k)), np.empty((self.rows, 4, 4))
        kept, values = [], self.joint_values(offsets)
        for rows in row_blocks(self.rows):
            poses = self._predicted(model, registration, values[rows], rows)
            residuals[rows], predicted[rows] = (
                self._residuals(poses[0], model.rigid, rows),
                poses[0].homogeneous(),
            )
            kept.append((rows, poses))
        jac = self.jacobian(model, offsets, registration) if with_jacobian else None
        return Linearization(residuals, jac, predicted, tuple(kept))

    def jacobian(
        self,
        model: KinematicModel,
        offsets: np.ndarray,
        registration: Registration | None = None,
        rows: slice = slice(None),
        out: np.ndarray | None = None,
        poses: tuple = (),
    ) -> np.ndarray:
        """The Jacobian (len(rows), k, n_params) of the data rows ``rows`` at the point of
        :meth:`evaluate` (a block of rows at a time keeps the memory low and the arrays in cache):
        the transposed view of a parameters-first array (n_params, k, len(rows)), ``out`` when given
        (zeros on entry; with 3 rows on its second axis for pose data, only the translation rows are
        made). ``poses``: :attr:`Linearization.poses` of :meth:`evaluate` at the same point, used
        when they hold these rows."""
        registration = self._registration(registration)
        if not model.rigid and self.jacobian_form != "adjoint":
            raise InvalidValueError(
                "a first-order (non-rigid) model needs the adjoint Jacobian (jacobian='adjoint'); "
                "Pinocchio's regressor assumes rigid placements"
            )
        values = self.joint_values(offsets)[rows]
        predicted, joints, others = next(
            (kept for block, kept in poses if block == rows), None
        ) or self._predicted(model, registration, values, rows)
        local = self.frame == "local" and self.measure == "pose" and not self.aligned
        if self.aligned and not model.rigid:
            raise InvalidValueError("internal: a first-order (non-rigid) model does not align")
        point = _JacobianPoint(
            predicted,
            joints,
            others,
            predicted.inverse(model.rigid) if local else None,
            registration.base,
            regressor_columns(self, model, registration, predicted, (values, rows)),
        )
        layout = self.geometry.layout
        J = np.zeros((layout.size, self.k, len(predicted))) if out is None else out
        for k, (b, sl) in enumerate(zip(layout.blocks, layout.slices)):
            moved = self.block_rows[k][rows]
            if not np.any(moved):
                continue
            if b.kind == "compliance":
                J[sl.start] = self._compliance_column(k, point, rows, J.shape[1]) * moved
                continue
            block = J[sl.start : sl.start + (3 if b.translation_only else 6)]
            self._block_columns(k, float(offsets[k]), point, block)
            if not np.all(moved == 1.0):
                block *= moved
            if b.offset:
                J[sl.start + 6] = np.tensordot(self.geometry.block_twists[k], block, axes=1)
        return J.transpose(2, 1, 0)

    def joint_values(self, offsets: np.ndarray) -> np.ndarray:
        """The chain-joint values (N, n_joints) the rows are predicted at: the data's, deflected
        by the compliances in ``offsets`` (per block)."""
        if self.deflection is None:
            return self.values
        return self.deflection.applied(self.values, offsets)

    def _compliance_column(
        self, k: int, point: _JacobianPoint, rows: slice, width: int
    ) -> np.ndarray:
        """The column (width, rows) of compliance block ``k`` (the first ``width`` residual
        components): its joint's motion column (the twist ``S`` at the joint, in the residual's
        frame) times ``-tau`` of each row."""
        assert self.deflection is not None
        S = self.geometry.block_twists[k]
        motion = np.zeros((6, width, len(point.predicted)))
        a = self.block_joints.index(self.geometry.block_joint_ids[k])
        if point.regressor is not None:
            motion[:] = point.regressor(a, 0.0, S, 6)[:, :width]
        else:
            self._expressed(point.joints[a].before(point.base), point, motion)
        torque = self.deflection.torques[rows, self.deflection.blocks.index(k)]
        return np.tensordot(S, motion, axes=1) * -torque

    def _block_columns(self, k: int, offset: float, point: _JacobianPoint, out: np.ndarray) -> None:
        """The columns (width, k, rows) of block ``k``'s twist, with joint ``offset``, into ``out``
        (zeros on entry)."""
        geometry, b = self.geometry, self.geometry.layout.blocks[k]
        S, G = geometry.block_twists[k], point.base
        if b.kind == "joint":
            a = self.block_joints.index(geometry.block_joint_ids[k])
            if point.regressor is not None:
                out[:] = point.regressor(a, offset, S, out.shape[0])[:, : out.shape[1]]
                return
            W = point.joints[a]
            if offset != 0.0:
                W = W.times(joint_motion(S, np.array(-offset)))
            self._expressed(W.before(G), point, out)
        elif b.kind == "fixed":
            fixed = point.others[self.moved_fixed_frames.index(geometry.block_frames[k])]
            self._expressed(fixed.before(G), point, out)
        elif b.kind == "base":
            self._expressed(Poses.constant(G, len(point.predicted)), point, out)
        elif point.to_local is not None:  # marker: right-multiplied on the prediction itself
            for c in range(min(out.shape[:2])):
                out[c, c] = 1.0
        else:
            self._expressed(point.predicted, point, out)

    def _expressed(self, F: Poses, point: _JacobianPoint, out: np.ndarray) -> None:
        """The Ad columns of a device-frame pose ``F`` in the residual's frame, into ``out``."""
        if point.to_local is not None:
            F = point.to_local.compose(F)
        elif self.measure == "position" or self.aligned:  # R_pred times the local columns
            F = Poses(F.R, F.p - point.predicted.p)
        F.adjoint_columns(out)

    def _registration(self, registration: Registration | None) -> Registration:
        registration = registration or Registration.identity(self.keys)
        if registration.keys != self.keys:
            raise InvalidValueError(
                f"registration markers {list(registration.keys)} are not the data's "
                f"measured points {list(self.keys)}"
            )
        return registration

    def _predicted(
        self, model: KinematicModel, registration: Registration, values: np.ndarray, rows: slice
    ):
        """What the device measures at ``rows`` (joint ``values`` (len, n_joints)),
        ``T_device_base T_base_frame(q) T_frame_marker``, by :meth:`KinematicModel.kinematics`, and
        the base-frame poses of the frames the joint and fixed blocks multiply."""
        fids = np.asarray(model.frame_ids)[self.frame_index[rows]]
        trig = None if self.deflection else (self._sin[rows], self._cos[rows])  # of self.values
        frames, joints, others = model.kinematics(
            values, fids, self.block_joints, self.moved_fixed_frames, trig
        )
        predicted = frames.before(registration.base)
        markers = registration.markers
        if len(markers) == 1:
            predicted = predicted.times(markers[0])
        elif not np.allclose(markers, np.eye(4), rtol=0.0, atol=0.0):
            predicted = predicted.compose(Poses.of(markers[self.point_index[rows]]))
        return predicted, joints, others

    def _residuals(self, predicted: Poses, rigid: bool, rows: slice) -> np.ndarray:
        measured = self.measured[rows]
        if self._measured is None:  # positions
            return measured - predicted.p.T
        if not rigid:  # first-order models are not rigid
            oMg = predicted.homogeneous()
            E = (
                relative(oMg, measured)
                if self.frame == "local"
                else np.linalg.solve(np.swapaxes(oMg, 1, 2), np.swapaxes(measured, 1, 2)).swapaxes(
                    1, 2
                )
            )
            return log6_many(project_to_se3(E))
        inverse, measured_poses = predicted.inverse(), self._measured.rows(rows)
        E = (
            inverse.compose(measured_poses)
            if self.frame == "local"
            else measured_poses.compose(inverse)
        )
        return log6_many(E.homogeneous()) if len(E) <= FEW else log6_components(E.R, E.p)
