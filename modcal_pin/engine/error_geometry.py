"""Models with the local-POE errors applied: the error parameters' values, the geometry that
splits Pinocchio's merged placements back into the URDF's local origins, and the models built
from block transforms (:mod:`modcal_pin.engine.error_model` says which placements carry errors).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidValueError, UnknownNameError
from ..robot.model import KinematicModel
from ..robot.spatial import error_transform, exp6, is_rigid, log6_many, project_to_se3, relative
from ..robot.structure import Structure
from .error_model import MODES, ErrorLayout

TWIST_KINDS = ("joint", "fixed", "base", "marker")  # blocks whose columns are Ad of a pose


def local_origins(s: Structure) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """The URDF ``<origin>`` of every joint, split back out of Pinocchio's merged placements:
    {joint index: origin} for movable joints and {frame index: origin} for the other frames, each
    in the frame of its URDF parent link. All at once: one stacked product with the inverses of
    the parents' placements (their transposes when rigid)."""
    place, keys, pairs = s.frame_placements, [], []
    for f in s.parents_first[1:]:
        p = int(s.frame_parent_frame[f])
        if s.frame_kinds[f] == "joint":
            keys.append((True, int(s.frame_parent_joint[f])))
            pairs.append((place[p], s.joint_placements[keys[-1][1]]))
        else:
            same_segment = s.frame_parent_joint[p] == s.frame_parent_joint[f]
            keys.append((False, int(f)))
            pairs.append((place[p] if same_segment else np.eye(4), place[f]))
    stacked = np.reshape(pairs, (-1, 2, 4, 4))
    origins = relative(stacked[:, 0], stacked[:, 1])
    joints = {k: origin for (joint, k), origin in zip(keys, origins) if joint}
    return joints, {k: origin for (joint, k), origin in zip(keys, origins) if not joint}


@dataclass(frozen=True, eq=False)
class ErrorParameters:
    """Values of the error parameters of a layout [m, rad], read-only."""

    layout: ErrorLayout
    values: np.ndarray

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=float).reshape(-1)
        if values.size != self.layout.size:
            raise InvalidValueError(
                f"{values.size} error values given for a layout of {self.layout.size} parameters"
            )
        if not np.all(np.isfinite(values)):
            raise InvalidValueError("error parameters contain NaN or infinity")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)

    @classmethod
    def zeros(cls, layout: ErrorLayout) -> ErrorParameters:
        return cls(layout, np.zeros(layout.size))

    @classmethod
    def from_dict(cls, layout: ErrorLayout, values: dict) -> ErrorParameters:
        """Parameters from ``{name: value}``; names not given are zero."""
        x = np.zeros(layout.size)
        for name, value in values.items():
            x[layout.index(name)] = value
        return cls(layout, x)

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.layout.names, map(float, self.values)))

    def block(self, k: int) -> np.ndarray:
        return self.values[self.layout.slices[k]]


class ErrorGeometry:
    """A model split into local origins (URDF ``<origin>`` transforms) so error blocks can be
    applied.

    ``nominal_transforms`` holds, per block, the nominal local origin the block multiplies
    (identity for registration and compliance blocks). :meth:`build` recomposes a Pinocchio model
    from current block transforms and joint offsets, leaving every placement that no block touches
    bit-identical;
    registration and compliance blocks never change the model (a compliance bends a joint at the
    measured configurations: :mod:`modcal_pin.engine.compliance`).
    """

    def __init__(self, model: KinematicModel, layout: ErrorLayout):
        self.model, self.layout = model, layout
        s = self.structure = model.structure
        self.root_frame = next(
            f
            for f in s.parents_first
            if s.frame_kinds[f] == "body" and s.frame_parent_joint[f] == 0
        )
        self._local_joint, self._local_frame = local_origins(s)
        joint_frame = {
            int(s.frame_parent_joint[f]): f for f, k in enumerate(s.frame_kinds) if k == "joint"
        }
        self.block_frames: list[
            int
        ] = []  # frame index of each block: JOINT frame, FIXED_JOINT frame, root
        nominal = []
        for b in layout.blocks:
            if b.kind in ("joint", "compliance"):  # a compliance: the joint it bends
                j = s.joint_names.index(b.name) if b.name in s.joint_names else -1
                if j not in joint_frame:
                    raise UnknownNameError(f"joint {b.name!r} is not a movable joint of the model")
                self.block_frames.append(joint_frame[j])
                nominal.append(self._local_joint[j] if b.kind == "joint" else np.eye(4))
            elif b.kind == "fixed":
                f = s.frame(b.name, "fixed_joint")
                f = s.frame(b.name, "op_frame") if f is None else f
                if f is None:
                    raise UnknownNameError(f"{b.name!r} is not a fixed joint of the model")
                self.block_frames.append(f)
                nominal.append(self._local_frame[f])
            else:  # registration: outside the robot
                self.block_frames.append(self.root_frame)
                nominal.append(np.eye(4))
        self.nominal_transforms = np.array(nominal).reshape(len(nominal), 4, 4)
        self.block_joint_ids = [
            int(s.frame_parent_joint[f]) if b.kind in ("joint", "compliance") else 0
            for b, f in zip(layout.blocks, self.block_frames)
        ]
        self.block_twists = [s.joint_twists[j] for j in self.block_joint_ids]

    def rotation_rows(self) -> np.ndarray | None:
        """``psi`` (n, n) with a pose Jacobian's rotation rows ``J_r = J_t psi`` row by row, or
        None where a column is not of that form (a compliance's, a contact target's). A twist
        block's columns are ``Ad = [[R, hat(p) R], [0, R]]`` of some pose: its rotation column
        ``c`` sees in the rotation rows what its translation column ``c`` sees in the translation
        rows, and a joint offset's column, ``Ad S``, the translation columns times the twist's
        rotation part."""
        layout = self.layout
        psi = np.zeros((layout.size, layout.size))
        for k, (b, sl) in enumerate(zip(layout.blocks, layout.slices)):
            if b.kind not in TWIST_KINDS:
                return None
            if b.translation_only:
                continue
            v = np.arange(sl.start, sl.start + 3)
            psi[v, v + 3] = 1.0
            if b.offset:
                psi[v, sl.start + 6] = self.block_twists[k][3:]
        return psi

    def transforms(self, params: ErrorParameters, mode: str = "rigid") -> np.ndarray:
        """Block transforms (nb, 4, 4): nominal local origins with the errors applied."""
        if mode not in MODES:
            raise InvalidValueError(f"error mode {mode!r}; allowed: {MODES}")
        return np.array(
            [
                T0 @ error_transform(b.twist(params.block(k)), mode == "first_order")
                for k, (b, T0) in enumerate(zip(self.layout.blocks, self.nominal_transforms))
            ]
        ).reshape(-1, 4, 4)

    def offsets(self, params: ErrorParameters) -> np.ndarray:
        """Joint offsets per block (0 for blocks without one); a compliance block's compliance."""
        return np.array(
            [params.block(k)[-1] if b.offset else 0.0 for k, b in enumerate(self.layout.blocks)]
        )

    def parameters(self, transforms: np.ndarray, offsets: np.ndarray) -> ErrorParameters:
        """Error parameters of block transforms, ``xi = log(T0^-1 T)`` (the paper's eq. 35)."""
        values: list[float] = []
        E = relative(self.nominal_transforms, transforms)
        twists = log6_many(E if is_rigid(E) else project_to_se3(E))  # non-rigid: first order
        for k, b in enumerate(self.layout.blocks):
            xi = twists[k]
            if not b.is_scalar:
                values.extend(b.values_of(xi))
            if b.offset:
                values.append(offsets[k])
        return ErrorParameters(self.layout, np.array(values))

    def build(
        self, transforms: np.ndarray, offsets: np.ndarray, rigid: bool = True
    ) -> KinematicModel:
        """A new model whose block local origins are ``transforms`` and joint offsets ``offsets``
        (``rigid=False`` when the transforms are the paper's first-order, non-orthonormal ones)."""
        s = self.structure
        joint_block = {
            self.block_joint_ids[k]: k
            for k, b in enumerate(self.layout.blocks)
            if b.kind == "joint"
        }
        frame_block = {
            self.block_frames[k]: k for k, b in enumerate(self.layout.blocks) if b.kind == "fixed"
        }
        joint_placements, frame_placements = {}, {}
        place = {0: np.eye(4)}
        changed = {0: False}
        for f in s.parents_first[1:]:
            p = int(s.frame_parent_frame[f])
            if s.frame_kinds[f] == "joint":
                j = int(s.frame_parent_joint[f])
                k = joint_block.get(j)
                if k is not None or changed[p]:
                    M = place[p] @ (transforms[k] if k is not None else self._local_joint[j])
                    if k is not None and offsets[k] != 0.0:
                        M = M @ exp6(self.block_twists[k] * offsets[k])
                    joint_placements[j] = M
                place[f], changed[f] = np.eye(4), False
                continue
            in_segment = s.frame_parent_joint[p] == s.frame_parent_joint[f]
            parent, parent_changed = (place[p], changed[p]) if in_segment else (np.eye(4), False)
            k = frame_block.get(f)
            if k is None and not parent_changed:
                place[f], changed[f] = s.frame_placements[f], False
                continue
            place[f], changed[f] = (
                parent @ (transforms[k] if k is not None else self._local_frame[f]),
                True,
            )
            frame_placements[f] = place[f]
        return self.model.with_placements(joint_placements, frame_placements, rigid)

    @staticmethod
    def local_origin(model: KinematicModel, urdf_joint: str) -> np.ndarray:
        """The URDF ``<origin>`` (4, 4) of a joint of ``model``."""
        s = model.structure
        joints, frames = local_origins(s)
        f = s.frame(urdf_joint, "joint")
        if f is not None:
            return joints[int(s.frame_parent_joint[f])]
        f = s.frame(urdf_joint, "fixed_joint")
        if f is not None:
            return frames[f]
        raise UnknownNameError(f"joint {urdf_joint!r} is not in the model")

    def edited_joints(self) -> tuple[str, ...]:
        """URDF joints whose ``<origin>`` the robot blocks change (registration and compliance
        blocks change none)."""
        return tuple(dict.fromkeys(b.name for b in self.layout.blocks if b.is_geometry))


def apply_errors(
    model: KinematicModel, params: ErrorParameters, mode: str = "rigid"
) -> KinematicModel:
    """A new model with the error parameters applied, rigidly (``Exp``) or to first order (the
    paper)."""
    geometry = ErrorGeometry(model, params.layout)
    return geometry.build(
        geometry.transforms(params, mode), geometry.offsets(params), rigid=mode == "rigid"
    )
