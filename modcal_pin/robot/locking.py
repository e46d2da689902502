"""Locked joints: joints held at a value for good (a gripper, a floating or planar root), so that
they need no data column and are not calibrated. A Pinocchio model with them locked is built by
``pinocchio.buildReducedModel``: each becomes a fixed frame carrying its motion at that value.

Values are given per joint in the user's terms, not Pinocchio's configuration entries: revolute
and continuous joints one angle [rad], prismatic joints one length [m], planar joints ``x, y,
theta`` [m, m, rad], floating (free-flyer) joints ``x, y, z, roll, pitch, yaw`` [m, rad] and
spherical joints ``roll, pitch, yaw`` [rad] (URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)); no value
is the joint's neutral configuration (zero, the identity).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidValueError, UnknownNameError
from .chains import names_hint
from .joint_limits import LIMIT_TOLERANCE_M, LIMIT_TOLERANCE_RAD

# Pinocchio joint -> (what its values are, how many)
VALUE_FORMS = {
    "JointModelFreeFlyer": ("x, y, z, roll, pitch, yaw (m, rad)", 6),
    "JointModelPlanar": ("x, y, theta (m, m, rad)", 3),
    "JointModelSpherical": ("roll, pitch, yaw (rad)", 3),
    "JointModelSphericalZYX": ("roll, pitch, yaw (rad)", 3),
}
REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
CONTINUOUS = (
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
)
PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def parse_lock(texts: Iterable[str] | None) -> dict[str, tuple[float, ...]]:
    """``JOINT=V1,V2,...`` (or ``JOINT`` alone: its neutral value) strings as {joint: values}."""
    out: dict[str, tuple[float, ...]] = {}
    for text in texts or ():
        name, _, values = str(text).partition("=")
        name = name.strip()
        try:
            numbers = tuple(float(v) for v in values.split(",")) if values.strip() else ()
        except ValueError:
            numbers = (float("nan"),)
        if not name or not all(np.isfinite(numbers)):
            raise InvalidValueError(
                f"lock {text!r}: give JOINT=VALUE (numbers separated by commas, rad or m), or "
                "JOINT alone for its neutral value"
            )
        if name in out:
            raise InvalidValueError(f"joint {name!r} is locked twice; lock each joint once")
        out[name] = numbers
    return out


def _configuration(joint, values: tuple[float, ...], name: str) -> np.ndarray:
    """The joint's Pinocchio configuration entries (nq,) for its values in the user's terms."""
    kind = joint.shortname()
    label = kind.removeprefix("JointModel")
    if kind in REVOLUTE + CONTINUOUS + PRISMATIC:
        form, count = ("one length (m)" if kind in PRISMATIC else "one angle (rad)"), 1
    elif kind in VALUE_FORMS:
        form, count = VALUE_FORMS[kind]
    else:
        raise InvalidValueError(
            f"joint {name!r} is a {label} joint, which can be locked only at its neutral "
            "configuration: give the joint's name alone"
        )
    if len(values) != count:
        raise InvalidValueError(
            f"lock {name}={','.join(f'{v:g}' for v in values)}: a {label} joint takes {form}"
        )
    v = np.array(values)
    if kind in CONTINUOUS:
        return np.array([np.cos(v[0]), np.sin(v[0])])
    if kind == "JointModelPlanar":
        return np.array([v[0], v[1], np.cos(v[2]), np.sin(v[2])])
    if kind in ("JointModelFreeFlyer", "JointModelSpherical"):
        return np.concatenate([v[:-3], pin.Quaternion(pin.rpy.rpyToMatrix(*v[-3:])).coeffs()])
    if kind == "JointModelSphericalZYX":
        return v[::-1]  # Pinocchio's order: the angles about z, y, x
    return v


def lock_joints(
    model: pin.Model, lock: Mapping[str, tuple[float, ...]], source: str | None = None
) -> pin.Model:
    """A copy of ``model`` with the joints of ``lock`` ({joint name: values}, see the module) fixed
    at those values. An unknown joint, values of the wrong count, or a value past a limit (beyond
    the limit tolerance) is an :class:`InvalidValueError` / :class:`UnknownNameError`."""
    if not lock:
        return model.copy()
    q = pin.neutral(model)
    ids = []
    for name, values in lock.items():
        if not model.existJointName(name) or name == "universe":
            movable = [model.names[j] for j in range(1, model.njoints)]
            raise UnknownNameError(
                f"cannot lock {name!r}: not a movable joint of {source or 'the robot'} (fixed "
                f"joints are fixed already); movable joints: {names_hint(movable)}"
            )
        j = model.getJointId(name)
        joint = model.joints[j]
        entries = (
            _configuration(joint, tuple(values), name)
            if values
            else q[joint.idx_q : joint.idx_q + joint.nq]
        )
        if joint.shortname() in REVOLUTE + PRISMATIC:
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            prismatic = joint.shortname() in PRISMATIC
            tolerance = LIMIT_TOLERANCE_M if prismatic else LIMIT_TOLERANCE_RAD
            if not lo - tolerance <= entries[0] <= hi + tolerance:
                raise InvalidValueError(
                    f"lock {name}={entries[0]:g}: outside the joint's limits [{lo:.6g}, {hi:.6g}] "
                    f"({'m' if prismatic else 'rad'})"
                )
        q[joint.idx_q : joint.idx_q + joint.nq] = entries
        ids.append(j)
    reduced = pin.buildReducedModel(model, sorted(ids), q)
    for j in (
        ids
    ):  # pin 4.1 leaves a locked joint's frame its own parent frame: give it its link's again
        parent = model.frames[model.frames[model.getFrameId(model.names[j], pin.JOINT)].parentFrame]
        frame = reduced.frames[reduced.getFrameId(model.names[j], pin.FIXED_JOINT)]
        frame.parentFrame = reduced.getFrameId(parent.name, parent.type)
    return reduced
