"""Contacts for the solver: residuals and Jacobians of touches
(:mod:`modcal_pin.measurements.contacts`) in the chain's base frame, with the touched planes and
points as unknowns.

Every row has three residual components (unused ones carry zero weight). With ``p`` the tool point
(the measured frame's origin moved by its marker, unknown by default) and ``R`` the measured
frame's rotation, both by forward kinematics, a plane's frame ``T_P = (R_P, o_P)`` (its z axis the
normal ``n``) and ``p_P = R_P^T (p - o_P)``:

* plane: ``r = -z(p_P)``, the signed distance from the plane;
* flush: the same, and ``-x(a_P)``, ``-y(a_P)``: the tilts [rad] of the tool axis ``a = s R e_i``
  (``a_P = R_P^T a``) against the normal;
* point: ``r = o_Q - p`` (3);
* distance: on the first row of a pair, ``d - |p_1 - p_2|`` (the second row has none).

A robot step moves the tool pose by ``Exp(J dx) T`` (the world-frame Jacobian of
:mod:`modcal_pin.engine.residuals`): ``dp = J_v - [p]x J_w`` and ``da = J_w x a``. A plane block
moves ``T_P <- T_P Exp(0, 0, dz, rx, ry, 0)``: its height and tilts; the plane's slide within
itself and its spin about the normal change no residual and are not parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import ModcalError
from ..measurements.contacts import TOOL_AXES, ContactSet
from ..robot.model import KinematicModel
from ..robot.spatial import hat3
from .error_geometry import ErrorGeometry
from .error_model import ErrorBlock, ErrorLayout
from .noise_groups import NoiseGroup
from .parameterisation import State
from .priors import InformationPrior
from .registration import Registration
from .residuals import Linearization, Linearizer
from .robot_parameterisation import OnErrorGeometry

if TYPE_CHECKING:
    from .options import IdentifyOptions

MIN_TURN_RAD = float(np.radians(3.0))  # touches of one point must turn the tool this much apart


@dataclass(frozen=True)
class KnownTargets:
    """Planes and points known beforehand, in the chain's base frame: ``planes`` {name: (n (3,),
    d)} with ``n . p = d``, ``points`` {name: (3,)} [m]."""

    planes: dict
    points: dict


def plane_frame(normal: np.ndarray, offset: float, near: np.ndarray) -> np.ndarray:
    """A frame (4, 4) of the plane ``n . p = d``: z along ``n``, its origin the foot of ``near``."""
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    x = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(n, x), n])
    T[:3, 3] = near - (n @ near - offset) * n
    return T


class ContactParameterisation(OnErrorGeometry):
    """One robot and a :class:`ContactSet`: ``layout`` holds the robot's blocks, a ``tip`` block
    per measured frame, the point of the tool that touches (unless ``known_marker``; translation
    only unless there are flush rows, whose tool axis it also turns), then a ``plane`` block per
    touched plane and a ``point`` block per touched point not in ``known``."""

    known: InformationPrior | None = None  # the robot's prior is its tolerances alone
    position_sigma: np.ndarray | None = None
    k = 3
    # the tool point and the planes are judged like the robot (``max_std``): a tool offset within
    # the touched planes, seen only through noise, would otherwise bend the robot to fit it
    judged_registration = True

    def __init__(
        self,
        model: KinematicModel,
        contacts: ContactSet,
        layout: ErrorLayout,
        options: IdentifyOptions,
        known_marker: bool,
        known: KnownTargets,
    ):
        self.contacts, self.known_targets = contacts, known
        probe = contacts.probe()
        self.keys, self.point_index = probe.point_keys(model.frames)
        markers = () if known_marker else self.keys
        axis_unseen = "flush" not in contacts.kinds  # flush rows see the tool axis: its tilt too
        robot = layout.blocks + tuple(
            ErrorBlock("marker", key, translation_only=axis_unseen) for key in markers
        )  # the forward kinematics' layout: the touching tip is the measured frame's marker
        self.robot_layout = ErrorLayout(robot)
        tips = tuple(ErrorBlock("tip", key, translation_only=axis_unseen) for key in markers)
        targets = [
            ErrorBlock("plane", name)
            for name in dict.fromkeys(
                contacts.target_names("plane") + contacts.target_names("flush")
            )
            if name not in known.planes
        ] + [
            ErrorBlock("point", name, translation_only=True)
            for name in contacts.target_names("point")
            if name not in known.points
        ]
        self.layout = ErrorLayout(layout.blocks + tips + tuple(targets))
        self.geometry = ErrorGeometry(model, self.layout)
        sub = ErrorGeometry(model, self.robot_layout)
        self.linearizer = Linearizer(sub, probe, "pose", "world", "adjoint")
        self.rows = len(contacts)
        self.n_robot_blocks = len(robot)
        self.marker_blocks = {b.name: k for k, b in enumerate(robot) if b.kind == "marker"}
        self.target_blocks = {
            b.name: len(robot) + i for i, b in enumerate(targets)
        }  # plane or point name -> block
        self._rows = _RowIndex(contacts)
        self._check_turns(model)

    def _check_turns(self, model: KinematicModel) -> None:
        """Each fixed point's touches turn the tool: at least 3 orientations more than
        :data:`MIN_TURN_RAD` apart (nominal kinematics), else the tool offset stays unseen."""
        R = self.linearizer.evaluate(model, np.zeros(self.n_robot_blocks), None, False).predicted
        for name, rows in self._rows.points.items():
            distinct: list[np.ndarray] = []
            for r in rows:
                turns = [
                    np.arccos(np.clip((np.trace(D.T @ R[r, :3, :3]) - 1) / 2, -1, 1))
                    for D in distinct
                ]
                if all(t > MIN_TURN_RAD for t in turns):
                    distinct.append(R[r, :3, :3])
            if len(distinct) < 3:
                raise ModcalError(
                    f"fixed point {name!r}: its {len(rows)} touches (rows {list(rows + 1)}) have "
                    f"{len(distinct)} distinct orientation(s); touch it from at least 3 that "
                    f"differ by more than {np.degrees(MIN_TURN_RAD):.0f} degrees"
                )

    def registration(self, T: np.ndarray) -> Registration:
        """The markers of the point ``T`` (the base frame is the chain's own)."""
        markers = [
            T[self.marker_blocks[k]] if k in self.marker_blocks else np.eye(4) for k in self.keys
        ]
        return Registration(np.eye(4), self.keys, np.array(markers))

    def plane(self, T: np.ndarray, name: str) -> np.ndarray:
        """The frame (4, 4) of plane ``name`` at the point ``T``."""
        if name in self.target_blocks:
            return T[self.target_blocks[name]]
        normal, offset = self.known_targets.planes[name]
        return plane_frame(normal, offset, np.zeros(3))

    def point(self, T: np.ndarray, name: str) -> np.ndarray:
        """The position (3,) of point ``name`` at the point ``T``."""
        if name in self.target_blocks:
            return T[self.target_blocks[name]][:3, 3]
        return np.asarray(self.known_targets.points[name], dtype=float)

    def evaluate(self, model: KinematicModel, T: np.ndarray, off: np.ndarray) -> Linearization:
        lin = self.linearizer.evaluate(
            model, off[: self.n_robot_blocks], self.registration(T), with_jacobian=False
        )
        return Linearization(self._residuals(T, lin.predicted), None, lin.predicted, lin.poses)

    def _residuals(self, T: np.ndarray, predicted: np.ndarray) -> np.ndarray:
        r = np.zeros((self.rows, 3))
        p, R, index = predicted[:, :3, 3], predicted[:, :3, :3], self._rows
        for name, rows in index.planes.items():
            P = self.plane(T, name)
            local = (p[rows] - P[:3, 3]) @ P[:3, :3]
            r[rows, 0] = -local[:, 2]
        for rows, axis, sign, name in index.flush:
            P = self.plane(T, name)
            a = sign * R[rows, :, axis] @ P[:3, :3]
            r[rows, 1], r[rows, 2] = -a[:, 0], -a[:, 1]
        for name, rows in index.points.items():
            r[rows] = self.point(T, name) - p[rows]
        first, second = index.pairs
        r[first, 0] = index.lengths - np.linalg.norm(p[first] - p[second], axis=1)
        return r

    def jacobian(self, state: State, rows: slice, out: np.ndarray) -> np.ndarray:
        """The Jacobian (len(rows), 3, n), the transposed view of ``out`` (n, 3, len)."""
        wide = slice(max(rows.start - 1, 0), min(rows.stop + 1, self.rows))  # a pair's partner
        J = self.linearizer.jacobian(
            state.model,
            state.offsets[: self.n_robot_blocks],
            self.registration(state.T),
            wide,
        )  # (len(wide), 6, n_robot)
        P = state.linearization.predicted
        p = P[wide, :3, 3]
        dp = J[:, :3] - hat3(p) @ J[:, 3:]  # (len, 3, n_robot)
        rotation = J[:, 3:]
        self._fill(state.T, P, (rows, wide), (dp, rotation), out)
        return out.transpose(2, 1, 0)

    def _fill(self, T, P, at: tuple, motion: tuple, out: np.ndarray) -> None:
        """The Jacobian of the predictions (minus that of the residuals) of the rows ``at[0]``
        into ``out`` (n, 3, len) from the tool point's and rotation's motion ``motion``
        (len(at[1]), 3, n_robot) of the rows ``at[1]``."""
        rows, wide = at
        dp, rotation = motion
        nr, index = dp.shape[2], self._rows
        local = lambda i: i - rows.start  # noqa: E731
        near = lambda i: i - wide.start  # noqa: E731
        inside = np.arange(rows.start, rows.stop)
        for name, all_rows in index.planes.items():
            picked = all_rows[(all_rows >= rows.start) & (all_rows < rows.stop)]
            if not picked.size:
                continue
            F = self.plane(T, name)
            n = F[:3, 2]
            out[:nr, 0, local(picked)] = np.einsum("i,rin->nr", n, dp[near(picked)])
            block = self.target_blocks.get(name)
            if block is not None:
                start = self.layout.slices[block].start
                xy = (P[picked, :3, 3] - F[:3, 3]) @ F[:3, :2]
                out[start, 0, local(picked)] = -1.0
                out[start + 1, 0, local(picked)] = -xy[:, 1]
                out[start + 2, 0, local(picked)] = xy[:, 0]
        for all_rows, axis, sign, name in index.flush:
            picked = all_rows[(all_rows >= rows.start) & (all_rows < rows.stop)]
            if not picked.size:
                continue
            F = self.plane(T, name)
            a = sign * P[picked, :3, axis]
            for c, e in ((1, F[:3, 0]), (2, F[:3, 1])):
                out[:nr, c, local(picked)] = np.einsum(
                    "ri,rin->nr", np.cross(a, e), rotation[near(picked)]
                )
            block = self.target_blocks.get(name)
            if block is not None:
                start = self.layout.slices[block].start
                normal = a @ F[:3, 2]
                out[start + 2, 1, local(picked)] = -normal
                out[start + 1, 2, local(picked)] = normal
        for name, all_rows in index.points.items():
            picked = all_rows[(all_rows >= rows.start) & (all_rows < rows.stop)]
            if not picked.size:
                continue
            out[:nr, :, local(picked)] = np.transpose(dp[near(picked)], (2, 1, 0))
            block = self.target_blocks.get(name)
            if block is not None:
                start = self.layout.slices[block].start
                for c in range(3):
                    out[start + c, c, local(picked)] = -1.0
        first, second = index.pairs
        keep = np.isin(first, inside)
        if keep.any():
            a, b = first[keep], second[keep]
            u = P[a, :3, 3] - P[b, :3, 3]
            u /= np.linalg.norm(u, axis=1)[:, None]
            out[:nr, 0, local(a)] = np.einsum("ri,rin->nr", u, dp[near(a)] - dp[near(b)])

    def registered(self, T: np.ndarray, lin: Linearization) -> np.ndarray:
        """``T`` with each unknown plane and point at the closed-form fit to the predicted tool
        points: a plane through their centroid, normal to the flush rows' mean tool axis (else
        their least-squares plane); a point at their mean."""
        T, p, R = T.copy(), lin.predicted[:, :3, 3], lin.predicted[:, :3, :3]
        index = self._rows
        for name, rows in index.planes.items():
            if name not in self.target_blocks:
                continue
            axes = [
                sign * R[flush, :, axis]
                for flush, axis, sign, plane in index.flush
                if plane == name
            ]
            centre = p[rows].mean(axis=0)
            if axes:
                normal = np.concatenate(axes).mean(axis=0)
            else:
                normal = np.linalg.svd(p[rows] - centre)[2][-1]
            normal /= np.linalg.norm(normal)
            T[self.target_blocks[name]] = plane_frame(normal, normal @ centre, centre)
        for name, rows in index.points.items():
            if name in self.target_blocks:
                T[self.target_blocks[name]] = np.eye(4)
                T[self.target_blocks[name]][:3, 3] = p[rows].mean(axis=0)
        return T

    def residual_weights(self, noise_m: float, noise_rad: float) -> np.ndarray:
        """Weights 1/sigma (N, 3) of the residual components, zero on the unused ones."""
        w = np.zeros((self.rows, 3))
        index = self._rows
        for rows in index.planes.values():
            w[rows, 0] = 1.0 / noise_m
        for rows, *_ in index.flush:
            w[rows, 1:] = 1.0 / noise_rad
        for rows in index.points.values():
            w[rows] = 1.0 / noise_m
        w[index.pairs[0], 0] = 1.0 / noise_m
        return w

    def noise_groups(self, position: bool, orientation: bool) -> tuple[NoiseGroup, ...]:
        """One noise level per kind: the distances of plane, flush, point and distance rows, and
        the flush rows' tilts."""
        kinds, out = self.contacts, []
        for kind, components in (
            ("plane", slice(0, 1)),
            ("flush", slice(0, 1)),
            ("point", slice(0, 3)),
        ):
            rows = kinds.rows_of(kind)
            if position and rows.size:
                out.append(NoiseGroup("position", kind, rows, components))
        if position and self._rows.pairs[0].size:
            out.append(NoiseGroup("position", "distance", self._rows.pairs[0], slice(0, 1)))
        flush = kinds.rows_of("flush")
        if orientation and flush.size:
            out.append(NoiseGroup("orientation", "flush", flush, slice(1, 3)))
        return tuple(out)


class _RowIndex:
    """The rows of each target: planes (plane and flush rows), flush rows by plane and axis,
    points, and the distance pairs (first rows, second rows, lengths)."""

    def __init__(self, contacts: ContactSet):
        kinds, targets = contacts.kinds, contacts.targets
        by: dict[tuple[str, str], list[int]] = {}
        for i, (kind, target) in enumerate(zip(kinds, targets)):
            key = ("plane" if kind == "flush" else kind, target)
            by.setdefault(key, []).append(i)
        self.planes = {t: np.array(r) for (k, t), r in by.items() if k == "plane"}
        self.points = {t: np.array(r) for (k, t), r in by.items() if k == "point"}
        flush: dict[tuple[str, str], list[int]] = {}
        for i, (kind, target, axis) in enumerate(zip(kinds, targets, contacts.axes)):
            if kind == "flush":
                flush.setdefault((target, axis), []).append(i)
        self.flush = [
            (np.array(r), TOOL_AXES[axis][0], TOOL_AXES[axis][1], target)
            for (target, axis), r in flush.items()
        ]
        pairs = [r for (k, _), r in by.items() if k == "distance"]
        self.pairs = (
            np.array([r[0] for r in pairs], dtype=int),
            np.array([r[1] for r in pairs], dtype=int),
        )
        assert contacts.distance_m is not None
        self.lengths = contacts.distance_m[self.pairs[0]] if pairs else np.zeros(0)
