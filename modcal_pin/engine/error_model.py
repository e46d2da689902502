"""The local-POE error layer: which placements carry errors, and models with errors applied.

Every error block is a twist ``xi = (dx, dy, dz, rx, ry, rz)`` [m, rad] right-multiplied on a
local origin, i.e. on a URDF ``<origin>``, in the frame that origin defines:

* ``joint`` block of a movable joint k: ``origin_k <- origin_k Exp(xi_k)``; with the 7-parameter
  model also a joint offset ``dq_k`` [rad or m], baked as ``origin_k Exp(xi_k) Exp(s_k dq_k)``;
* ``fixed`` block of a fixed joint c (a tool or marker mount, or a virtual dyad):
  ``origin_c <- origin_c Exp(xi_c)``;
* registration blocks, which never touch the robot: ``base``, the measurement-device frame,
  ``T_device_base <- T_device_base Exp(xi)``, and ``marker``, a measured point's offset in its
  frame, ``T_frame_marker <- T_frame_marker Exp(xi)`` (translation only for position data).
  They are added by :func:`registration_blocks`; :mod:`modcal_pin.engine.registration` holds their values.

Pinocchio merges fixed joints into joint placements and frames; :class:`ErrorGeometry` splits
them back into local origins so that a block moves exactly what the URDF edit would move.
The paper's first-order form ``origin (I + hat(xi))`` is available as ``mode="first_order"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from ..robot.model import KinematicModel
from ..robot.spatial import error_transform, exp6, is_rigid, log6_many, project_to_se3, relative
from ..robot.structure import Structure

COMPONENTS = ("dx", "dy", "dz", "rx", "ry", "rz")
MODES = ("rigid", "first_order")
REGISTRATION_KINDS = ("base", "marker")


@dataclass(frozen=True)
class ErrorBlock:
    """One error block: ``kind`` is "joint" or "fixed" (the robot: ``name`` is the URDF joint), or
    "base" / "marker" (the registration: ``name`` is "base" or the measured point's key). A kit's
    blocks are "socket" and "connector" twists and "offset" blocks, a joint offset alone
    (:mod:`modcal_pin.kit.parameterisation`). ``translation_only`` blocks have only dx, dy, dz (a
    marker seen by position data)."""

    kind: str
    name: str
    offset: bool = False
    prismatic: bool = False
    translation_only: bool = False

    @property
    def components(self) -> tuple[str, ...]:
        if self.kind == "offset":
            return ("dq",)
        return (COMPONENTS[:3] if self.translation_only else COMPONENTS) + (
            ("dq",) if self.offset else ()
        )

    @property
    def size(self) -> int:
        return len(self.components)

    @property
    def is_registration(self) -> bool:
        return self.kind in REGISTRATION_KINDS

    @property
    def names(self) -> tuple[str, ...]:
        prefix = f"marker:{self.name}" if self.kind == "marker" else self.name
        return tuple(f"{prefix}.{c}" for c in self.components)

    @property
    def is_length(self) -> np.ndarray:
        """Which parameters are lengths [m] (translations, prismatic offsets) rather than angles."""
        return np.array(
            [c.startswith("d") and (c != "dq" or self.prismatic) for c in self.components]
        )

    def twist(self, values: np.ndarray) -> np.ndarray:
        """The block's 6-D twist from its parameter values (zeros for the absent rotation, and for
        an offset block)."""
        if self.kind == "offset":
            return np.zeros(6)
        return np.r_[values[:3], 0.0, 0.0, 0.0] if self.translation_only else np.asarray(values[:6])


@dataclass(frozen=True)
class ErrorLayout:
    """The ordered error blocks of a model; parameter vectors follow this order."""

    blocks: tuple[ErrorBlock, ...]

    @cached_property
    def names(self) -> tuple[str, ...]:
        return tuple(n for b in self.blocks for n in b.names)

    @property
    def size(self) -> int:
        return len(self.names)

    @cached_property
    def slices(self) -> tuple[slice, ...]:
        out, start = [], 0
        for b in self.blocks:
            out.append(slice(start, start + b.size))
            start += b.size
        return tuple(out)

    @cached_property
    def is_registration(self) -> np.ndarray:
        """Which parameters belong to the registration (device frame, markers) rather than the robot."""
        mask = np.array([b.is_registration for b in self.blocks for _ in range(b.size)], dtype=bool)
        mask.setflags(write=False)
        return mask

    @cached_property
    def is_length(self) -> np.ndarray:
        mask = (
            np.concatenate([b.is_length for b in self.blocks]) if self.blocks else np.zeros(0, bool)
        )
        mask.setflags(write=False)
        return mask

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise UnknownNameError(
                f"unknown error parameter {name!r}; parameters are named "
                f"'<joint>.<{'|'.join(COMPONENTS)}|dq>', e.g. {self.names[:3]}"
            ) from None


TOOL_MODES = (True, False, "auto")


def error_layout(
    model: KinematicModel,
    *,
    offsets: bool = False,
    tool: bool | str = "auto",
    fixed_joints: Sequence[str] = (),
) -> ErrorLayout:
    """The error blocks for calibrating ``model``.

    One joint block per chain joint (7 parameters with ``offsets``, the paper's 7-parameter model;
    6 otherwise); a fixed block on the fixed joint carrying each measured frame (the tool or marker
    mount, see :func:`tool_carrier`): ``tool="auto"`` for the frames that have one, ``True`` for
    all (an error if one has none), ``False`` for none; one on each named fixed joint in
    ``fixed_joints`` (e.g. the paper's virtual dyads). Only the robot: the registration (device
    frame, marker offsets) is added by :func:`registration_blocks`.
    """
    if tool not in TOOL_MODES:
        raise InvalidValueError(f"tool = {tool!r}; allowed: True, False, 'auto'")
    s = model.structure
    fixed_to_root = [
        name for name, fid in zip(model.frames, model.frame_ids) if s.frame_parent_joint[fid] == 0
    ]
    if fixed_to_root:
        raise ModcalError(
            f"measured frame(s) {fixed_to_root} sit on the robot's root link: no joint moves them, so "
            "their measurements say nothing about the kinematics; measure a frame behind at least one "
            f"movable joint (e.g. {s.frame_names[-1]!r})"
        )
    blocks = [
        ErrorBlock("joint", name, offsets, kind == "prismatic")
        for name, kind in zip(model.joints, model.joint_kinds)
    ]
    fixed = [_fixed_joint_frame(s, name) for name in fixed_joints]
    if tool:
        for name, fid in zip(model.frames, model.frame_ids):
            carrier = _mount(model, fid)
            if carrier is None and tool is True:
                raise ModcalError(
                    f"measured frame {name!r} is the link of movable joint "
                    f"{s.joint_names[s.frame_parent_joint[fid]]!r} and has no fixed joint of its own, so it cannot "
                    "carry a tool block; measure a frame behind a fixed joint (add a tool link to the URDF) or "
                    "calibrate without a tool block"
                )
            if carrier is not None:
                fixed.append(carrier)
    for fid in dict.fromkeys(fixed):
        blocks.append(ErrorBlock("fixed", s.frame_names[fid]))
    return ErrorLayout(tuple(blocks))


def registration_blocks(
    layout: ErrorLayout,
    point_keys: Sequence[str] = (),
    *,
    base: bool = True,
    translation_only: bool = False,
) -> ErrorLayout:
    """``layout`` (the robot) followed by the registration blocks: the device frame when ``base``,
    and one marker block per measured-point key in ``point_keys`` (3 parameters with
    ``translation_only``, for position data whose marker orientation nothing can see)."""
    if any(b.is_registration for b in layout.blocks):
        raise InvalidValueError("the layout already has registration blocks")
    blocks = list(layout.blocks)
    if base:
        blocks.append(ErrorBlock("base", "base"))
    blocks += [ErrorBlock("marker", key, translation_only=translation_only) for key in point_keys]
    return ErrorLayout(tuple(blocks))


def tool_carrier(model: KinematicModel, frame: str) -> str | None:
    """Name of the fixed joint whose ``<origin>`` places measured ``frame`` (the frame itself if it is
    a fixed joint), or None when the frame is the link of a movable (or locked) joint and so has no
    mount of its own."""
    carrier = _mount(model, model.frame_ids[model.frames.index(frame)])
    return None if carrier is None else model.structure.frame_names[carrier]


def _mount(model: KinematicModel, fid: int) -> int | None:
    """The frame of the fixed joint carrying frame ``fid`` (:func:`_carrier_frame`), but never a locked
    joint's: its URDF origin is not its frame's placement (that includes the joint's locked motion)."""
    carrier = _carrier_frame(model.structure, fid)
    return (
        None
        if carrier is None or model.structure.frame_names[carrier] in dict(model.locked)
        else carrier
    )


def _fixed_joint_frame(s: Structure, name: str) -> int:
    fid = s.frame(name, "fixed_joint")
    if fid is None:
        fixed = [n for n, k in zip(s.frame_names, s.frame_kinds) if k == "fixed_joint"]
        raise UnknownNameError(f"{name!r} is not a fixed joint of the model; fixed joints: {fixed}")
    return fid


def _carrier_frame(s: Structure, fid: int) -> int | None:
    kind = s.frame_kinds[fid]
    if kind in ("fixed_joint", "op_frame"):
        return fid
    parent = int(s.frame_parent_frame[fid])
    if kind == "body" and s.frame_kinds[parent] == "fixed_joint":
        return parent
    return None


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
    """A model split into local origins (URDF ``<origin>`` transforms) so error blocks can be applied.

    ``nominal_transforms`` holds, per block, the nominal local origin the block multiplies
    (identity for registration blocks). :meth:`build` recomposes a Pinocchio model from current
    block transforms and joint offsets, leaving every placement that no block touches bit-identical;
    registration blocks never change the model.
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
            if b.kind == "joint":
                j = s.joint_names.index(b.name) if b.name in s.joint_names else -1
                if j not in joint_frame:
                    raise UnknownNameError(f"joint {b.name!r} is not a movable joint of the model")
                self.block_frames.append(joint_frame[j])
                nominal.append(self._local_joint[j])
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
            int(s.frame_parent_joint[f]) if b.kind == "joint" else 0
            for b, f in zip(layout.blocks, self.block_frames)
        ]
        self.block_twists = [s.joint_twists[j] for j in self.block_joint_ids]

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
        """Joint offsets per block (0 for blocks without one)."""
        return np.array(
            [params.block(k)[6] if b.offset else 0.0 for k, b in enumerate(self.layout.blocks)]
        )

    def parameters(self, transforms: np.ndarray, offsets: np.ndarray) -> ErrorParameters:
        """Error parameters of block transforms, ``xi = log(T0^-1 T)`` (the paper's eq. 35)."""
        values: list[float] = []
        E = relative(self.nominal_transforms, transforms)
        twists = log6_many(E if is_rigid(E) else project_to_se3(E))  # non-rigid: first order
        for k, b in enumerate(self.layout.blocks):
            xi = twists[k]
            values.extend(xi[:3] if b.translation_only else xi)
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
        """URDF joints whose ``<origin>`` the robot blocks change (registration blocks change none)."""
        return tuple(dict.fromkeys(b.name for b in self.layout.blocks if not b.is_registration))


def apply_errors(
    model: KinematicModel, params: ErrorParameters, mode: str = "rigid"
) -> KinematicModel:
    """A new model with the error parameters applied, rigidly (``Exp``) or to first order (the paper)."""
    geometry = ErrorGeometry(model, params.layout)
    return geometry.build(
        geometry.transforms(params, mode), geometry.offsets(params), rigid=mode == "rigid"
    )
