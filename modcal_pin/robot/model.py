"""KinematicModel: a Pinocchio model, the frames that are measured, and the joints that move them.

Only the movable joints on the chains from the root to the measured frames are calibrated and
must appear in measurement data ("chain joints"); every other joint stays at its neutral value.
A model seen from a ``base`` frame of the robot itself (:meth:`KinematicModel.seen_from`, e.g. a
sole a humanoid stands on, or a camera on its head) measures each frame relative to that base,
``T_base_frame = T_root_base^-1 T_root_frame``, and its chain joints are those on the paths between
the base and the measured frames: the joints both share move neither relative to the other.
Joint values are one scalar per chain joint: radians for revolute and continuous joints, metres
for prismatic joints (continuous joints, nq = 2 in Pinocchio, are converted here).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from .chains import JOINT_KINDS, chain_joints, check_paths, frame_hint
from .joint_limits import JointLimits
from .kinematics import Poses, coordinate_axis
from .structure import Structure, frozen

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


@dataclass(frozen=True, eq=False)
class KinematicModel(JointLimits):
    """A Pinocchio model with its measured frames; immutable (never hands out its ``pin.Model``).

    ``frames``: names of the measured frames; ``joints``: the chain joints in Pinocchio order;
    ``joint_kinds``: "revolute", "continuous" or "prismatic" for each; ``joint_twists``: (n, 6) unit
    twists of the chain joints in their own joint frame (linear first); ``source_urdf``: the URDF
    text this model (or its nominal) was built from, None for a bare ``pin.Model``. ``rigid``:
    False for the paper's first-order (non-orthonormal) error models, whose forward kinematics is
    the plain product of placement matrices (eq. 5). ``locked``: ((URDF joint, values), ...) held
    for good (:mod:`modcal_pin.robot.locking`), never calibrated. ``mimic``: ((follower, leader,
    multiplier, offset), ...) of the URDF's ``<mimic>`` joints (a follower's value is multiplier *
    leader + offset). ``base``: the frame the measured frames are seen from (None: the root).
    """

    name: str
    frames: tuple[str, ...]
    source_urdf: str | None
    source: str | None
    package_dirs: tuple[str, ...]
    _model: pin.Model = field(repr=False)
    rigid: bool = True
    locked: tuple[tuple[str, tuple[float, ...]], ...] = ()
    mimic: tuple[tuple[str, str, float, float], ...] = ()
    # the chain joints' twists when known already (a model with other placements only): the
    # tree's structure, made by a Pinocchio pass, is then left until something asks for it
    _known_twists: np.ndarray | None = field(default=None, repr=False, kw_only=True)
    base: str | None = field(default=None, kw_only=True)
    joints: tuple[str, ...] = field(init=False)
    joint_kinds: tuple[str, ...] = field(init=False)
    joint_ids: tuple[int, ...] = field(init=False, repr=False)
    frame_ids: tuple[int, ...] = field(init=False, repr=False)
    base_id: int | None = field(init=False, repr=False)
    joint_twists: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        model = self._model
        if not self.frames:
            raise InvalidValueError(
                "no measured frame given; name at least one frame of the model "
                f"({frame_hint('', (f.name for f in model.frames if f.name != 'universe'))})"
            )
        if len(set(self.frames)) != len(self.frames):
            raise InvalidValueError(f"measured frames repeat a name: {list(self.frames)}")
        frame_ids = tuple(self._lookup_frame(model, name, self.source) for name in self.frames)
        base_id = None if self.base is None else self._lookup_frame(model, self.base, self.source)
        chain = sorted(chain_joints(model, frame_ids, base_id))
        if self.base is not None and base_id is not None:
            check_paths(model, self.frames, frame_ids, self.base, base_id)
        kinds = []
        for j in chain:
            kind = JOINT_KINDS.get(model.joints[j].shortname())
            if kind is None:
                raise ModcalError(
                    f"joint '{model.names[j]}' ({model.joints[j].shortname()}) is on the chain "
                    "of a "
                    "measured frame; only revolute, continuous and prismatic joints can be "
                    "calibrated: lock it at a value "
                    f"(--lock {model.names[j]}=VALUES; modcal_pin.robot.locking)"
                )
            kinds.append(kind)
        twists = self._known_twists
        if twists is None:
            twists = frozen(self.structure.joint_twists[list(chain)].reshape(len(chain), 6))
        set_ = object.__setattr__
        set_(self, "frame_ids", frame_ids)
        set_(self, "base_id", base_id)
        set_(self, "joint_ids", tuple(chain))
        set_(self, "joints", tuple(model.names[j] for j in chain))
        set_(self, "joint_kinds", tuple(kinds))
        set_(self, "joint_twists", twists)

    @staticmethod
    def _lookup_frame(model: pin.Model, name: str, source: str | None) -> int:
        """The frame called ``name``; when a link and a joint share it, the link (BODY) frame."""
        ids = (
            [i for i, f in enumerate(model.frames) if f.name == name]
            if isinstance(name, str)
            else []
        )
        if not ids or name == "universe":
            raise UnknownNameError(
                f"unknown frame {name!r}{f' in {source}' if source else ''}; "
                f"{frame_hint(name, (f.name for f in model.frames if f.name != 'universe'))}"
            )
        preference = (pin.BODY, pin.FIXED_JOINT, pin.OP_FRAME, pin.SENSOR, pin.JOINT)
        return min(ids, key=lambda i: preference.index(model.frames[i].type))

    @cached_property
    def structure(self) -> Structure:
        """The kinematic tree (frames, joints, placements, twists) as read-only arrays."""
        return Structure.of(self._model)

    @property
    def nq(self) -> int:
        """Size of a Pinocchio configuration of this model."""
        return self._model.nq

    # -- derived models --------------------------------------------------------------------------
    def with_placements(
        self,
        joint_placements: Mapping[int, np.ndarray],
        frame_placements: Mapping[int, np.ndarray],
        rigid: bool = True,
    ) -> KinematicModel:
        """The same robot with other placements: ``joint_placements`` {joint index: (4, 4) in its
        parent joint's frame} and ``frame_placements`` {frame index: (4, 4) in its parent joint's
        frame}; ``rigid`` False for the paper's first-order (non-orthonormal) placements."""
        model = self._model.copy()
        for j, M in joint_placements.items():
            model.jointPlacements[j] = pin.SE3(np.asarray(M, dtype=float))
        for f, M in frame_placements.items():
            model.frames[f].placement = pin.SE3(np.asarray(M, dtype=float))
        return replace(
            self, _model=model, rigid=rigid and self.rigid, _known_twists=self.joint_twists
        )

    def with_pinocchio_model(self, model: pin.Model, rigid: bool = True) -> KinematicModel:
        """The same robot description, frames and source, with other kinematic values (e.g.
        calibrated)."""
        return KinematicModel(
            self.name,
            self.frames,
            self.source_urdf,
            self.source,
            self.package_dirs,
            model,
            rigid,
            self.locked,
            self.mimic,
            base=self.base,
        )

    def seen_from(self, base: str | None) -> KinematicModel:
        """The same robot measuring its frames relative to its own frame ``base`` (None: the
        root): the chain joints become those on the paths between ``base`` and each measured
        frame (an error names a frame no movable joint moves relative to the base)."""
        if base == self.base:
            return self
        return replace(self, base=base, _known_twists=None)

    def pinocchio_model(self) -> pin.Model:
        """A copy of the Pinocchio model (the model itself is never handed out)."""
        return self._model.copy()

    # -- configurations ---------------------------------------------------------------------------
    def configurations(self, values: ArrayLike) -> np.ndarray:
        """Pinocchio configurations (N, nq) from chain-joint values (N, n_joints); other joints
        neutral."""
        values = self.check_values(values)
        Q = np.tile(pin.neutral(self._model), (values.shape[0], 1))
        for k, (j, kind) in enumerate(zip(self.joint_ids, self.joint_kinds)):
            iq = self._model.joints[j].idx_q
            if kind == "continuous":
                Q[:, iq], Q[:, iq + 1] = np.cos(values[:, k]), np.sin(values[:, k])
            else:
                Q[:, iq] = values[:, k]
        return Q

    # -- Pinocchio configurations (q of size nq) ---------------------------------------------------
    def check_configurations(self, q: ArrayLike) -> np.ndarray:
        """Pinocchio configurations as an (N, nq) float array; (nq,) is one row. Shape and
        finiteness are checked (an :class:`InvalidValueError` otherwise)."""
        try:
            Q = np.array(q, dtype=float)
        except (TypeError, ValueError):
            raise InvalidValueError(
                f"configurations must be numbers, an (N, {self.nq}) or ({self.nq},) array "
                f"of Pinocchio configurations; got a {type(q).__name__}"
            ) from None
        if Q.ndim == 1:
            Q = Q[None, :]
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise InvalidValueError(
                f"Pinocchio configurations have shape {np.shape(q)}; expected (N, {self.nq}) or "
                f"({self.nq},) for this model (nq = {self.nq}; continuous joints take 2 entries, "
                f"cos and sin)"
            )
        bad = np.argwhere(~np.isfinite(Q))
        if bad.size:
            row, index = (int(v) for v in bad[0])
            raise InvalidValueError(
                f"Pinocchio configuration row {row} (0-based) has {Q[row, index]} at q[{index}]; "
                "configurations must be finite"
            )
        return Q

    def chain_values(self, q: ArrayLike, tolerance: float = 1e-6) -> np.ndarray:
        """Chain-joint values (N, n_joints) from Pinocchio configurations (N, nq) or (nq,), the
        inverse of :meth:`configurations`: one scalar per chain joint (rad, or m for prismatic
        joints); continuous joints (cos, sin pairs) become ``atan2(sin, cos)`` in (-pi, pi]. Joints
        off the chains of the measured frames are ignored. A (cos, sin) pair whose norm is off 1 by
        more than ``tolerance`` is an :class:`InvalidValueError`."""
        Q = self.check_configurations(q)
        values = np.empty((Q.shape[0], self.n_joints))
        for k, (j, kind) in enumerate(zip(self.joint_ids, self.joint_kinds)):
            iq = self._model.joints[j].idx_q
            if kind == "continuous":
                c, s = Q[:, iq], Q[:, iq + 1]
                norm = np.hypot(c, s)
                bad = np.flatnonzero(np.abs(norm - 1.0) > tolerance)
                if bad.size:
                    row = int(bad[0])
                    raise InvalidValueError(
                        f"Pinocchio configuration row {row} (0-based): continuous joint "
                        f"{self.joints[k]!r} has (cos, sin) = ({c[row]:.6g}, {s[row]:.6g}) at "
                        f"q[{iq}:{iq + 2}], of norm {norm[row]:.6g}; "
                        "it must be a unit vector (normalise q, e.g. pinocchio.normalize)"
                    )
                values[:, k] = np.arctan2(s, c)
            else:
                values[:, k] = Q[:, iq]
        return values

    def frame_placements_q(self, q: ArrayLike, frame: str | int | np.ndarray = 0) -> np.ndarray:
        """World poses T_world_frame (N, 4, 4) (T_base_frame with a base) of a measured frame
        (name, index into ``frames``, or one index per row) at full Pinocchio configurations
        (N, nq) or (nq,), e.g. from ``pinocchio.randomConfiguration``; the Pinocchio counterpart
        of :meth:`frame_placements`.
        Only the chain joints move a measured frame, so the other entries of ``q`` do not change the
        result."""
        Q = self.check_configurations(q)
        index = self._frame_index(frame, Q.shape[0])
        values = self.chain_values(Q)  # checks the (cos, sin) pairs of continuous joints too
        if not self.rigid:
            return self.kinematics(values, [self.frame_ids[i] for i in index])[0].homogeneous()
        return self._placements(Q, index)

    def _placements(self, Q: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Pinocchio's poses (N, 4, 4) of the measured frames ``index`` (per row) at the full
        configurations ``Q``, relative to the base frame when there is one."""
        model, data = self._model, self._model.createData()
        out = np.empty((Q.shape[0], 4, 4))
        for n, row in enumerate(Q):
            pin.forwardKinematics(model, data, row)
            oMf = pin.updateFramePlacement(model, data, self.frame_ids[index[n]])
            if self.base_id is not None:
                oMf = pin.updateFramePlacement(model, data, self.base_id).actInv(oMf)
            out[n] = oMf.homogeneous
        return out

    # -- forward kinematics ----------------------------------------------------------------------
    def frame_placements(self, values: ArrayLike, frame: str | int | np.ndarray = 0) -> np.ndarray:
        """World poses T_world_frame (N, 4, 4) (T_base_frame with a base) of a measured frame
        (name, index into ``frames``, or one index per row) at chain-joint values (N, n_joints)."""
        Q = self.configurations(values)
        index = self._frame_index(frame, Q.shape[0])
        if not self.rigid:
            return self.kinematics(values, [self.frame_ids[i] for i in index])[0].homogeneous()
        return self._placements(Q, index)

    def frame_regressors(
        self, values: np.ndarray, frame_ids: np.ndarray, joints: Sequence[int]
    ) -> np.ndarray:
        """Pinocchio's frame kinematic regressor, one pass per row at chain-joint ``values``
        (N, n_joints): of each row's frame (``frame_ids``, one frame index per row) in its LOCAL
        frame, restricted to the 6 columns of each of ``joints`` (joint indices):
        (N, 6, 6 * len(joints))."""
        if self.base_id is not None:
            raise InvalidValueError(
                "a chain seen from a base frame needs the adjoint Jacobian (jacobian='adjoint'); "
                "Pinocchio's regressor is of a frame in the root's"
            )
        Q = self.configurations(values)
        model, data = self._model, self._model.createData()
        index = np.array([6 * (j - 1) + c for j in joints for c in range(6)], dtype=int)
        columns: slice | np.ndarray = index
        if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
            columns = slice(int(index[0]), int(index[0]) + index.size)  # a view, not a copy per row
        out = np.empty((Q.shape[0], 6, 6 * len(joints)))
        for n, frame in enumerate(int(f) for f in frame_ids):
            pin.forwardKinematics(model, data, Q[n])
            pin.updateFramePlacement(model, data, frame)
            out[n] = pin.computeFrameKinematicRegressor(model, data, frame, pin.LOCAL)[:, columns]
        return out

    def kinematics(
        self,
        values: ArrayLike,
        frame_ids: Sequence[int] | np.ndarray,
        joint_ids: Sequence[int] = (),
        other_frames: Sequence[int] = (),
        trig: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[Poses, list[Poses], list[Poses]]:
        """World poses (in the base frame, when there is one) by plain products of placement
        matrices (eq. 5) over all rows at once; valid for the paper's non-rigid placements too.

        At chain-joint ``values`` (N, n_joints), returns the poses of ``frame_ids`` (one frame index
        per row); those of the chain joints ``joint_ids`` (joint indices) before their own motion,
        ``T_{0,i-1}(q) T_{i-1,i}(0)``; and those of ``other_frames`` (indices of frames on the
        chains, the same for every row). ``trig``: (sin, cos) of ``values``, when known."""
        values = self.check_values(values)
        model, N = self._model, values.shape[0]
        world = {0: Poses.constant(np.eye(4), N)}  # joint index -> its world poses
        before = {}
        for k, j in enumerate(self.joint_ids):
            parent, placement = (
                self._joint_pose(world, model.parents[j], N),
                self._joint_placements[k],
            )
            before[j] = parent if placement is None else parent.times(placement)
            axis, sign = self._joint_axes[k]
            if axis is not None and trig is not None:
                world[j] = before[j].turned(axis, sign * trig[0][:, k], trig[1][:, k])
            else:
                turn = None if trig is None else (trig[0][:, k], trig[1][:, k])
                world[j] = before[j].moved(self.joint_twists[k], values[:, k], turn)

        def frame(f: int) -> Poses:
            parent = self._joint_pose(world, model.frames[f].parentJoint, N)
            return parent.times(model.frames[f].placement.homogeneous)

        frame_ids = np.asarray(frame_ids, dtype=int)
        if frame_ids.size and np.all(frame_ids == frame_ids[0]):
            poses = frame(int(frame_ids[0]))
        else:
            poses = Poses(np.empty((3, 3, N)), np.empty((3, N)))
            for f in sorted(set(frame_ids.tolist())):  # (np.unique would import numpy.ma)
                rows = frame_ids == f
                some = frame(int(f)).rows(rows)
                poses.R[:, :, rows], poses.p[:, rows] = some.R, some.p
        joints, others = [before[j] for j in joint_ids], [frame(int(f)) for f in other_frames]
        if self.base_id is None:
            return poses, joints, others
        seen = frame(self.base_id).inverse(self.rigid)  # T_base_root
        return (
            seen.compose(poses),
            [seen.compose(p) for p in joints],
            [seen.compose(p) for p in others],
        )

    @cached_property
    def _joint_axes(self) -> list[tuple[int | None, float]]:
        """Per chain joint, :func:`coordinate_axis` of its twist."""
        return [coordinate_axis(twist) for twist in self.joint_twists]

    @cached_property
    def _joint_placements(self) -> list[np.ndarray | None]:
        """Per chain joint, its placement (4, 4) in its parent joint's frame (None: identity)."""
        placements = [self._model.jointPlacements[j].homogeneous for j in self.joint_ids]
        return [None if np.array_equal(M, np.eye(4)) else M for M in placements]

    def _joint_pose(self, world: dict, j: int, n: int) -> Poses:
        """The root-frame poses of joint ``j`` (``world``'s, else, for a joint the base and the
        measured frames share, its pose at the neutral configuration: its motion cancels)."""
        if j not in world:
            world[j] = Poses.constant(self._neutral_placements[j], n)
        return world[j]

    @cached_property
    def _neutral_placements(self) -> np.ndarray:
        """(njoints, 4, 4): every joint's root-frame pose at the neutral configuration."""
        model = self._model
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        return np.array([M.homogeneous for M in data.oMi])

    def _frame_index(self, frame, n: int) -> np.ndarray:
        if isinstance(frame, str):
            if frame not in self.frames:
                raise UnknownNameError(
                    f"frame {frame!r} is not measured; measured frames: {list(self.frames)}"
                )
            frame = self.frames.index(frame)
        index = np.broadcast_to(np.asarray(frame, dtype=int), (n,))
        if index.size and (index.min() < 0 or index.max() >= len(self.frames)):
            raise InvalidValueError(f"frame index out of range 0..{len(self.frames) - 1}")
        return index
