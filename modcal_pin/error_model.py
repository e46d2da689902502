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
  They are added by :func:`registration_blocks`; :mod:`modcal_pin.registration` holds their values.

Pinocchio merges fixed joints into joint placements and frames; :class:`ErrorGeometry` splits
them back into local origins so that a block moves exactly what the URDF edit would move.
The paper's first-order form ``origin (I + hat(xi))`` is available as ``mode="first_order"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from .exceptions import InvalidValueError, ModcalError, UnknownNameError
from .model import KinematicModel
from .spatial import error_transform, exp6, log6, relative

COMPONENTS = ("dx", "dy", "dz", "rx", "ry", "rz")
MODES = ("rigid", "first_order")
REGISTRATION_KINDS = ("base", "marker")


@dataclass(frozen=True)
class ErrorBlock:
    """One error block: ``kind`` is "joint" or "fixed" (the robot: ``name`` is the URDF joint), or
    "base" / "marker" (the registration: ``name`` is "base" or the measured point's key).
    ``translation_only`` blocks have only dx, dy, dz (a marker seen by position data)."""

    kind: str
    name: str
    offset: bool = False
    prismatic: bool = False
    translation_only: bool = False

    @property
    def components(self) -> tuple[str, ...]:
        return (COMPONENTS[:3] if self.translation_only else COMPONENTS) + (("dq",) if self.offset else ())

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
        return np.array([c.startswith("d") and (c != "dq" or self.prismatic) for c in self.components])

    def twist(self, values: np.ndarray) -> np.ndarray:
        """The block's 6-D twist from its parameter values (zeros for the absent rotation)."""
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

    def robot(self) -> "ErrorLayout":
        """The layout without its registration blocks."""
        return ErrorLayout(tuple(b for b in self.blocks if not b.is_registration))

    @cached_property
    def is_length(self) -> np.ndarray:
        mask = np.concatenate([b.is_length for b in self.blocks]) if self.blocks else np.zeros(0, bool)
        mask.setflags(write=False)
        return mask

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise UnknownNameError(f"unknown error parameter {name!r}; parameters are named "
                                   f"'<joint>.<{'|'.join(COMPONENTS)}|dq>', e.g. {self.names[:3]}") from None


TOOL_MODES = (True, False, "auto")


def error_layout(model: KinematicModel, *, offsets: bool = False, tool: bool | str = "auto",
                 fixed_joints=()) -> ErrorLayout:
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
    pm = model._model
    blocks = [ErrorBlock("joint", name, offsets, kind == "prismatic")
              for name, kind in zip(model.joints, model.joint_kinds)]
    fixed = [_fixed_joint_frame(pm, name) for name in fixed_joints]
    if tool:
        for name, fid in zip(model.frames, model.frame_ids):
            carrier = _carrier_frame(pm, fid)
            if carrier is None and tool is True:
                raise ModcalError(
                    f"measured frame {name!r} is the link of movable joint {pm.names[pm.frames[fid].parentJoint]!r} "
                    "and has no fixed joint of its own, so it cannot carry a tool block; measure a frame behind a "
                    "fixed joint (add a tool link to the URDF) or calibrate without a tool block")
            if carrier is not None:
                fixed.append(carrier)
    for fid in dict.fromkeys(fixed):
        blocks.append(ErrorBlock("fixed", pm.frames[fid].name))
    return ErrorLayout(tuple(blocks))


def registration_blocks(layout: ErrorLayout, point_keys=(), *, base: bool = True,
                        translation_only: bool = False) -> ErrorLayout:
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
    a fixed joint), or None when the frame is the link of a movable joint and so has no mount of its own."""
    fid = model.frame_ids[model.frames.index(frame)]
    carrier = _carrier_frame(model._model, fid)
    return None if carrier is None else model._model.frames[carrier].name


def _fixed_joint_frame(pm: pin.Model, name: str) -> int:
    fid = pm.getFrameId(name, pin.FIXED_JOINT) if pm.existFrame(name, pin.FIXED_JOINT) else None
    if fid is None:
        fixed = [f.name for f in pm.frames if f.type == pin.FIXED_JOINT]
        raise UnknownNameError(f"{name!r} is not a fixed joint of the model; fixed joints: {fixed}")
    return fid


def _carrier_frame(pm: pin.Model, fid: int) -> int | None:
    frame = pm.frames[fid]
    if frame.type in (pin.FIXED_JOINT, pin.OP_FRAME):
        return fid
    if frame.type == pin.BODY and pm.frames[frame.parentFrame].type == pin.FIXED_JOINT:
        return frame.parentFrame
    return None


@dataclass(frozen=True, eq=False)
class ErrorParameters:
    """Values of the error parameters of a layout [m, rad], read-only."""

    layout: ErrorLayout
    values: np.ndarray

    def __post_init__(self):
        values = np.array(self.values, dtype=float).reshape(-1)
        if values.size != self.layout.size:
            raise InvalidValueError(f"{values.size} error values given for a layout of {self.layout.size} parameters")
        if not np.all(np.isfinite(values)):
            raise InvalidValueError("error parameters contain NaN or infinity")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)

    @classmethod
    def zeros(cls, layout: ErrorLayout) -> "ErrorParameters":
        return cls(layout, np.zeros(layout.size))

    @classmethod
    def from_dict(cls, layout: ErrorLayout, values: dict) -> "ErrorParameters":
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
        pm = model._model
        self._frame_order = _parents_first(pm)
        self.root_frame = next(f for f in self._frame_order
                               if pm.frames[f].type == pin.BODY and pm.frames[f].parentJoint == 0)
        place = [pm.frames[f].placement.homogeneous for f in range(len(pm.frames))]
        self._local_frame = {}
        self._local_joint = {}
        for f in self._frame_order[1:]:
            fr = pm.frames[f]
            parent = place[fr.parentFrame] if pm.frames[fr.parentFrame].parentJoint == fr.parentJoint else np.eye(4)
            if fr.type == pin.JOINT:
                self._local_joint[fr.parentJoint] = relative(place[fr.parentFrame], pm.jointPlacements[fr.parentJoint].homogeneous)
            else:
                self._local_frame[f] = relative(parent, place[f])
        joint_frame = {pm.frames[f].parentJoint: f for f in range(len(pm.frames)) if pm.frames[f].type == pin.JOINT}
        self.block_frames: list[int] = []   # frame index of each block: JOINT frame, FIXED_JOINT frame, root
        nominal = []
        for b in layout.blocks:
            if b.kind == "joint":
                j = pm.getJointId(b.name)
                if j >= pm.njoints or j not in joint_frame:
                    raise UnknownNameError(f"joint {b.name!r} is not a movable joint of the model")
                self.block_frames.append(joint_frame[j])
                nominal.append(self._local_joint[j])
            elif b.kind == "fixed":
                f = next((i for i, fr in enumerate(pm.frames)
                          if fr.name == b.name and fr.type in (pin.FIXED_JOINT, pin.OP_FRAME)), None)
                if f is None:
                    raise UnknownNameError(f"{b.name!r} is not a fixed joint of the model")
                self.block_frames.append(f)
                nominal.append(self._local_frame[f])
            else:   # registration: outside the robot
                self.block_frames.append(self.root_frame)
                nominal.append(np.eye(4))
        self.nominal_transforms = np.array(nominal).reshape(len(nominal), 4, 4)
        self.block_joint_ids = [pm.frames[f].parentJoint if b.kind == "joint" else 0
                                for b, f in zip(layout.blocks, self.block_frames)]
        data = pm.createData()
        pin.forwardKinematics(pm, data, pin.neutral(pm))   # joint motion subspaces: the unit twists
        self.block_twists = [np.array(data.joints[j].S).reshape(6) if j else np.zeros(6) for j in self.block_joint_ids]

    def transforms(self, params: ErrorParameters, mode: str = "rigid") -> np.ndarray:
        """Block transforms (nb, 4, 4): nominal local origins with the errors applied."""
        if mode not in MODES:
            raise InvalidValueError(f"error mode {mode!r}; allowed: {MODES}")
        return np.array([T0 @ error_transform(b.twist(params.block(k)), mode == "first_order")
                         for k, (b, T0) in enumerate(zip(self.layout.blocks, self.nominal_transforms))]).reshape(-1, 4, 4)

    def offsets(self, params: ErrorParameters) -> np.ndarray:
        """Joint offsets per block (0 for blocks without one)."""
        return np.array([params.block(k)[6] if b.offset else 0.0 for k, b in enumerate(self.layout.blocks)])

    def parameters(self, transforms: np.ndarray, offsets: np.ndarray) -> ErrorParameters:
        """Error parameters of block transforms, ``xi = log(T0^-1 T)`` (the paper's eq. 35)."""
        values = []
        for k, b in enumerate(self.layout.blocks):
            xi = log6(relative(self.nominal_transforms[k], transforms[k]))
            values.extend(xi[:3] if b.translation_only else xi)
            if b.offset:
                values.append(offsets[k])
        return ErrorParameters(self.layout, np.array(values))

    def build(self, transforms: np.ndarray, offsets: np.ndarray, rigid: bool = True) -> KinematicModel:
        """A new model whose block local origins are ``transforms`` and joint offsets ``offsets``
        (``rigid=False`` when the transforms are the paper's first-order, non-orthonormal ones)."""
        src = self.model._model
        pm = src.copy()
        joint_block = {self.block_joint_ids[k]: k for k, b in enumerate(self.layout.blocks) if b.kind == "joint"}
        frame_block = {self.block_frames[k]: k for k, b in enumerate(self.layout.blocks) if b.kind == "fixed"}
        place = {0: np.eye(4)}
        changed = {0: False}
        for f in self._frame_order[1:]:
            fr = src.frames[f]
            p = fr.parentFrame
            if fr.type == pin.JOINT:
                j = fr.parentJoint
                k = joint_block.get(j)
                if k is not None or changed[p]:
                    origin = transforms[k] if k is not None else self._local_joint[j]
                    M = place[p] @ origin
                    if k is not None and offsets[k] != 0.0:
                        M = M @ exp6(self.block_twists[k] * offsets[k])
                    pm.jointPlacements[j] = pin.SE3(M)
                place[f], changed[f] = np.eye(4), False
                continue
            in_segment = src.frames[p].parentJoint == fr.parentJoint
            parent, parent_changed = (place[p], changed[p]) if in_segment else (np.eye(4), False)
            k = frame_block.get(f)
            if k is None and not parent_changed:
                place[f], changed[f] = src.frames[f].placement.homogeneous, False
                continue
            local = transforms[k] if k is not None else self._local_frame[f]
            place[f], changed[f] = parent @ local, True
            pm.frames[f].placement = pin.SE3(place[f])
        return self.model.with_pinocchio_model(pm, rigid and self.model.rigid)

    def local_origin(self, model: KinematicModel, urdf_joint: str) -> np.ndarray:
        """The URDF ``<origin>`` (4, 4) of a joint of ``model`` (same structure as this geometry's model)."""
        pm = model._model
        if pm.existFrame(urdf_joint, pin.JOINT):
            f = pm.getFrameId(urdf_joint, pin.JOINT)
            return relative(pm.frames[pm.frames[f].parentFrame].placement.homogeneous,
                            pm.jointPlacements[pm.frames[f].parentJoint].homogeneous)
        if pm.existFrame(urdf_joint, pin.FIXED_JOINT):
            f = pm.getFrameId(urdf_joint, pin.FIXED_JOINT)
            p = pm.frames[f].parentFrame
            parent = pm.frames[p].placement.homogeneous if pm.frames[p].parentJoint == pm.frames[f].parentJoint else np.eye(4)
            return relative(parent, pm.frames[f].placement.homogeneous)
        raise UnknownNameError(f"joint {urdf_joint!r} is not in the model")

    def edited_joints(self) -> tuple[str, ...]:
        """URDF joints whose ``<origin>`` the robot blocks change (registration blocks change none)."""
        return tuple(dict.fromkeys(b.name for b in self.layout.blocks if not b.is_registration))

    def ancestors(self, fid: int) -> set[int]:
        """Frames on the path from the root to frame ``fid`` (through joints), itself included."""
        pm = self.model._model
        out = set()
        while fid not in out:
            out.add(fid)
            fid = pm.frames[fid].parentFrame
        return out


def _parents_first(pm: pin.Model) -> list[int]:
    order, seen = [], set()

    def visit(f: int):
        if f in seen:
            return
        parent = pm.frames[f].parentFrame
        if parent != f:
            visit(parent)
        seen.add(f)
        order.append(f)

    for f in range(len(pm.frames)):
        visit(f)
    return order


def apply_errors(model: KinematicModel, params: ErrorParameters, mode: str = "rigid") -> KinematicModel:
    """A new model with the error parameters applied, rigidly (``Exp``) or to first order (the paper)."""
    geometry = ErrorGeometry(model, params.layout)
    return geometry.build(geometry.transforms(params, mode), geometry.offsets(params), rigid=mode == "rigid")
