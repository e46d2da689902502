"""The local-POE error layer: which placements carry errors (the models with errors applied are
:mod:`modcal_pin.engine.error_geometry`).

Every error block is a twist ``xi = (dx, dy, dz, rx, ry, rz)`` [m, rad] right-multiplied on a
local origin, i.e. on a URDF ``<origin>``, in the frame that origin defines:

* ``joint`` block of a movable joint k: ``origin_k <- origin_k Exp(xi_k)``; with the 7-parameter
  model also a joint offset ``dq_k`` [rad or m], baked as ``origin_k Exp(xi_k) Exp(s_k dq_k)``;
* ``fixed`` block of a fixed joint c (a tool or marker mount, or a virtual dyad):
  ``origin_c <- origin_c Exp(xi_c)``;
* ``compliance`` block of a movable joint k: one compliance ``c_k`` [rad/(N m), or m/N for a
  prismatic joint]; the joint deflects by ``-c_k tau_k(q)`` under its gravity torque
  (:mod:`modcal_pin.engine.compliance`), and no ``<origin>`` changes. Added by
  :func:`compliance_blocks`;
* registration blocks, which never touch the robot: ``base``, the measurement-device frame,
  ``T_device_base <- T_device_base Exp(xi)``, and ``marker``, a measured point's offset in its
  frame, ``T_frame_marker <- T_frame_marker Exp(xi)`` (translation only for position data). They are
  added by :func:`registration_blocks`; :mod:`modcal_pin.engine.registration` holds their values;
  and a contact's unknowns (:mod:`modcal_pin.engine.contact_parameterisation`): ``plane``, a
  touched plane's frame (z: its normal) moved by ``(dz, rx, ry)``, its height and tilts (the other
  three components slide it within itself), ``point``, a touched fixed point, by
  ``(dx, dy, dz)``, and ``tip``, the point of the tool that touches (a marker of its own).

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
from ..robot.structure import Structure

COMPONENTS = ("dx", "dy", "dz", "rx", "ry", "rz")
MODES = ("rigid", "first_order")
REGISTRATION_KINDS = ("base", "marker", "tip", "plane", "point")
PLANE_COMPONENTS = ("dz", "rx", "ry")  # the twist components of a plane block: indices 2, 3, 4
SCALAR_KINDS = ("offset", "compliance")


@dataclass(frozen=True)
class ErrorBlock:
    """One error block: ``kind`` is "joint" or "fixed" (the robot: ``name`` is the URDF joint), or
    "base" / "marker" (the registration: ``name`` is "base" or the measured point's key). A kit's
    blocks are "socket" and "connector" twists and "offset" blocks, a joint offset alone
    (:mod:`modcal_pin.kit.parameterisation`). A "compliance" block is a movable joint's compliance
    alone (one value, ``c``). ``translation_only`` blocks have only dx, dy, dz (a marker seen by
    position data)."""

    kind: str
    name: str
    offset: bool = False
    prismatic: bool = False
    translation_only: bool = False

    @property
    def components(self) -> tuple[str, ...]:
        if self.kind == "offset":
            return ("dq",)
        if self.kind == "compliance":
            return ("c",)
        if self.kind == "plane":
            return PLANE_COMPONENTS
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
    def is_scalar(self) -> bool:
        """One value added by a step, no twist (a kit's joint offset, a compliance)."""
        return self.kind in SCALAR_KINDS

    @property
    def is_geometry(self) -> bool:
        """Whether the block moves a URDF ``<origin>`` (or a joint's zero)."""
        return not (self.is_registration or self.kind == "compliance")

    @property
    def names(self) -> tuple[str, ...]:
        named = self.kind in REGISTRATION_KINDS and self.kind != "base"  # not a URDF joint
        prefix = f"{self.kind}:{self.name}" if named else self.name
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
        if self.is_scalar:
            return np.zeros(6)
        if self.kind == "plane":
            return np.r_[0.0, 0.0, values[:3], 0.0]
        return np.r_[values[:3], 0.0, 0.0, 0.0] if self.translation_only else np.asarray(values[:6])

    def values_of(self, twist: np.ndarray) -> np.ndarray:
        """The block's parameter values (joint offset aside) of a 6-D twist, :meth:`twist`'s
        inverse on the block's components."""
        if self.kind == "plane":
            return np.asarray(twist[2:5])
        return np.asarray(twist[:3] if self.translation_only else twist[:6])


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
        """Which parameters belong to the registration (device frame, markers) rather than the
        robot."""
        mask = np.array([b.is_registration for b in self.blocks for _ in range(b.size)], dtype=bool)
        mask.setflags(write=False)
        return mask

    @cached_property
    def is_compliance(self) -> np.ndarray:
        """Which parameters are joint compliances."""
        mask = np.array([b.kind == "compliance" for b in self.blocks for _ in range(b.size)], bool)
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
    fixed_to_root = [  # (seen from a base frame, the root link moves too)
        name
        for name, fid in zip(model.frames, model.frame_ids)
        if s.frame_parent_joint[fid] == 0 and model.base is None
    ]
    if fixed_to_root:
        raise ModcalError(
            f"measured frame(s) {fixed_to_root} sit on the robot's root link: no joint moves them, "
            "so their measurements say nothing about the kinematics; measure a frame behind at "
            f"least one movable joint (e.g. {s.frame_names[-1]!r})"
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
                    f"{s.joint_names[s.frame_parent_joint[fid]]!r} and has no fixed joint of its "
                    "own, so it cannot carry a tool block; measure a frame behind a fixed joint "
                    "(add a tool link to the URDF) or calibrate without a tool block"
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


def compliance_blocks(layout: ErrorLayout, joints: Sequence[str]) -> ErrorLayout:
    """``layout`` (the robot's) with a compliance block for each of ``joints`` (chain joints of
    its joint blocks) after its geometry blocks."""
    joint_blocks = {b.name: b for b in layout.blocks if b.kind == "joint"}
    unknown = [j for j in joints if j not in joint_blocks]
    if unknown:
        raise UnknownNameError(
            f"compliance on {unknown}: not a movable joint of the layout; joints: "
            f"{list(joint_blocks)}"
        )
    if any(b.is_registration or b.kind == "compliance" for b in layout.blocks):
        raise InvalidValueError("the layout already has compliance or registration blocks")
    blocks = layout.blocks + tuple(
        ErrorBlock("compliance", j, offset=True, prismatic=joint_blocks[j].prismatic)
        for j in joints
    )
    return ErrorLayout(blocks)


def tool_carrier(model: KinematicModel, frame: str) -> str | None:
    """Name of the fixed joint whose ``<origin>`` places measured ``frame`` (the frame itself if it
    is a fixed joint), or None when the frame is the link of a movable (or locked) joint and so has
    no mount of its own."""
    carrier = _mount(model, model.frame_ids[model.frames.index(frame)])
    return None if carrier is None else model.structure.frame_names[carrier]


def _mount(model: KinematicModel, fid: int) -> int | None:
    """The frame of the fixed joint carrying frame ``fid`` (:func:`_carrier_frame`), but never a
    locked joint's: its URDF origin is not its frame's placement (that includes the joint's locked
    motion)."""
    carrier = _carrier_frame(model.structure, fid)
    return (
        None
        if not carrier or model.structure.frame_names[carrier] in dict(model.locked)
        else carrier
    )  # (frame 0 is Pinocchio's universe, no URDF joint)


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
