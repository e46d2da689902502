"""Universal Robots kinematics files: a calibration written as ur_description's
``kinematics_params``.

ur_description builds a UR arm from a YAML file ``kinematics.{shoulder, upper_arm, forearm,
wrist_1, wrist_2, wrist_3}.{x, y, z, roll, pitch, yaw}`` (m, rad) plus ``kinematics.hash``: each
section is the ``<origin>`` (xyz, URDF rpy) of one of the six joints shoulder_pan_joint ...
wrist_3_joint, each turning about its own z axis. The fixed joints around them (base_link ->
base_link_inertia, a half turn about z; wrist_3_link -> flange -> tool0, and the base and ft_frame
frames) come from the macro itself, so a correction of those cannot go into the file: it is kept as
a separate base or tool (TCP) offset, never dropped.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from lxml import etree

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from ..output.calibration import Calibration
from ..robot.model import KinematicModel
from ..robot.spatial import log6, matrix_to_quaternion, relative, rpy_near, rpy_to_matrix
from ..yaml_files import load_yaml

# (kinematics section, joint, its parent link, its child link), in chain order
UR_CHAIN = (
    ("shoulder", "shoulder_pan_joint", "base_link_inertia", "shoulder_link"),
    ("upper_arm", "shoulder_lift_joint", "shoulder_link", "upper_arm_link"),
    ("forearm", "elbow_joint", "upper_arm_link", "forearm_link"),
    ("wrist_1", "wrist_1_joint", "forearm_link", "wrist_1_link"),
    ("wrist_2", "wrist_2_joint", "wrist_1_link", "wrist_2_link"),
    ("wrist_3", "wrist_3_joint", "wrist_2_link", "wrist_3_link"),
)
UR_FIXED = (
    ("base_link-base_link_inertia", "base_link", "base_link_inertia"),
    ("wrist_3-flange", "wrist_3_link", "flange"),
    ("flange-tool0", "flange", "tool0"),
)
VALUES = ("x", "y", "z", "roll", "pitch", "yaw")
UNCHANGED = 1e-12  # an origin this close (m, rad) to the nominal is not an offset
AGREEMENT = 1e-6  # a factory file's origins and the URDF's agree to this (m, rad)
LAYOUT = (
    "ur_description's kinematics_params: kinematics.{shoulder, upper_arm, forearm, wrist_1, "
    "wrist_2, wrist_3}.{x, y, z, roll, pitch, yaw} and kinematics.hash"
)


@dataclass(frozen=True)
class UrJoint:
    """One top-level URDF joint: type, parent and child links, ``<origin>`` (4, 4) and its written
    rpy."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    rpy: np.ndarray
    axis: tuple[float, ...]


@dataclass(frozen=True)
class UrArm:
    """A ur_description arm found in a URDF: ``prefix`` (tf_prefix), its six joint names in chain
    order, every top-level joint, and the joints before shoulder_pan (root to base_link_inertia)
    and after wrist_3 (its subtree)."""

    prefix: str
    joints: tuple[str, ...]
    all_joints: dict[str, UrJoint]
    before: tuple[str, ...]
    after: tuple[str, ...]


@dataclass(frozen=True)
class Offset:
    """A calibrated change the six origins cannot hold: ``joint`` (a fixed joint), ``where`` "tool"
    (after wrist_3), "base" (before shoulder_pan) or "other" (a side frame such as ``base``), and
    ``correction`` = T_nominal^-1 T_calibrated (4, 4), in the joint's child frame."""

    joint: str
    where: str
    correction: np.ndarray

    def as_dict(self) -> dict:
        T = self.correction
        return {
            "joint": self.joint,
            "where": self.where,
            "frame": "the joint's child link",
            "xyz": T[:3, 3].tolist(),
            "rpy": rpy_near(T[:3, :3], np.zeros(3)).tolist(),
            "quaternion": matrix_to_quaternion(T[:3, :3]).tolist(),
            "correction": log6(T).tolist(),
        }


@dataclass(frozen=True)
class UrKinematics:
    """The six kinematics sections {section: (x, y, z, roll, pitch, yaw)} (m, rad) and the offsets
    outside them."""

    sections: dict[str, tuple[float, ...]]
    offsets: tuple[Offset, ...]

    def origins(self) -> dict[str, np.ndarray]:
        """{section: the joint origin (4, 4) it places}."""
        out = {}
        for section, values in self.sections.items():
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = rpy_to_matrix(np.array(values[3:])), values[:3]
            out[section] = T
        return out


def _floats(text: str | None, default: str, where: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in (text if text is not None else default).split()])
    except ValueError:
        values = np.array([])
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise InvalidValueError(f"{where}: {text!r} is not three finite numbers")
    return values


def urdf_joints(text: str, source: str) -> dict[str, UrJoint]:
    try:
        robot = etree.fromstring(text.encode("utf-8"))
    except etree.XMLSyntaxError as err:
        raise ModcalError(f"{source}: not a URDF ({err})") from None
    out = {}
    for joint in robot.iterchildren("joint"):
        name, origin = joint.get("name"), joint.find("origin")
        xyz = _floats(
            origin.get("xyz") if origin is not None else None,
            "0 0 0",
            f"{source}: joint {name!r} xyz",
        )
        rpy = _floats(
            origin.get("rpy") if origin is not None else None,
            "0 0 0",
            f"{source}: joint {name!r} rpy",
        )
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = rpy_to_matrix(rpy), xyz
        parent, child, axis = joint.find("parent"), joint.find("child"), joint.find("axis")
        out[name] = UrJoint(
            name,
            joint.get("type"),
            parent.get("link") if parent is not None else "",
            child.get("link") if child is not None else "",
            T,
            rpy,
            tuple(_floats(axis.get("xyz") if axis is not None else None, "1 0 0", name)),
        )
    return out


def ur_arm(model: KinematicModel) -> UrArm:
    """The ur_description arm of ``model``'s URDF (any ur_type, any tf_prefix), or a ModcalError
    saying what is missing."""
    source = model.source or model.name
    if model.source_urdf is None:
        raise ModcalError(
            f"{source}: a UR kinematics file needs the robot as a URDF "
            "(a ur_description xacro output)"
        )
    joints = urdf_joints(model.source_urdf, source)
    need = (
        "the six joints shoulder_pan_joint ... wrist_3_joint of ur_description, revolute about z, "
        "on links base_link_inertia ... wrist_3_link, with base_link-base_link_inertia, "
        "wrist_3-flange and flange-tool0"
    )
    pans = [name for name in joints if name.endswith("shoulder_pan_joint")]
    if len(pans) != 1:
        found = (
            "no joint named [prefix]shoulder_pan_joint"
            if not pans
            else f"several arms ({', '.join(pans)})"
        )
        raise ModcalError(
            f"{source} is not a ur_description UR arm ({found}); UR kinematics need {need}"
        )
    prefix = pans[0][: -len("shoulder_pan_joint")]
    for _, name, parent, child in UR_CHAIN:
        why = _chain_problem(
            joints.get(prefix + name), prefix + name, prefix + parent, prefix + child
        )
        if why:
            raise ModcalError(
                f"{source} is not a ur_description UR arm ({why}); UR kinematics need {need}"
            )
    for name, parent, child in UR_FIXED:
        joint = joints.get(prefix + name)
        if (
            joint is None
            or joint.kind != "fixed"
            or (joint.parent, joint.child) != (prefix + parent, prefix + child)
        ):
            raise ModcalError(
                f"{source} is not a ur_description UR arm (no fixed joint {prefix + name!r} from "
                f"{prefix + parent!r} to {prefix + child!r}); UR kinematics need {need}"
            )
    return UrArm(
        prefix,
        tuple(prefix + name for _, name, _, _ in UR_CHAIN),
        joints,
        _path_to(joints, prefix + "base_link_inertia"),
        _subtree(joints, prefix + "wrist_3_link"),
    )


def _chain_problem(joint: UrJoint | None, name: str, parent: str, child: str) -> str | None:
    """What keeps ``joint`` from being the UR chain joint ``name`` from link ``parent`` to
    ``child``."""
    if joint is None:
        return f"no joint {name!r}"
    if joint.kind not in ("revolute", "continuous"):
        return f"joint {name!r} is {joint.kind}, not revolute"
    if (joint.parent, joint.child) != (parent, child):
        return (
            f"joint {name!r} links {joint.parent!r} -> {joint.child!r}, not {parent!r} -> {child!r}"
        )
    if joint.axis != (0.0, 0.0, 1.0):
        return f"joint {name!r} turns about {' '.join(map(repr, joint.axis))}, not z (0 0 1)"
    return None


def _path_to(joints: dict[str, UrJoint], link: str) -> tuple[str, ...]:
    by_child = {j.child: j for j in joints.values()}
    path: list[str] = []
    while link in by_child and len(path) <= len(joints):
        path.append(by_child[link].name)
        link = by_child[link].parent
    return tuple(reversed(path))


def _subtree(joints: dict[str, UrJoint], link: str) -> tuple[str, ...]:
    out, links = [], [link]
    while links:
        here = links.pop()
        for joint in joints.values():
            if joint.parent == here and joint.name not in out:
                out.append(joint.name)
                links.append(joint.child)
    return tuple(out)


def ur_kinematics(model: KinematicModel, calibration: Calibration) -> UrKinematics:
    """The six sections of ``model`` (a ur_description URDF) with ``calibration``'s origins put in
    (rpy chosen nearest the URDF's own), and every calibrated change of another joint as an offset.
    A calibration joint the URDF lacks is an UnknownNameError."""
    arm = ur_arm(model)
    unknown = [name for name in calibration.origins if name not in arm.all_joints]
    if unknown:
        raise UnknownNameError(
            f"the calibration sets joints the robot {model.name!r} lacks: {', '.join(unknown)}"
        )
    sections = {}
    for (section, *_), name in zip(UR_CHAIN, arm.joints):
        nominal = arm.all_joints[name]
        T = calibration.origins.get(name, nominal.origin)
        sections[section] = tuple(
            float(v) + 0.0 for v in (*T[:3, 3], *rpy_near(T[:3, :3], nominal.rpy))
        )
    offsets = []
    for name, T in calibration.origins.items():
        if name in arm.joints:
            continue
        correction = relative(arm.all_joints[name].origin, np.asarray(T))
        if np.abs(correction - np.eye(4)).max() <= UNCHANGED:
            continue
        where = "tool" if name in arm.after else "base" if name in arm.before else "other"
        offsets.append(Offset(name, where, correction))
    return UrKinematics(sections, tuple(offsets))


def ur_kinematics_yaml(kinematics: UrKinematics, digest: str, comments: list[str]) -> str:
    """The kinematics_params YAML: ``comments`` (lines, without '#') first, floats exact (repr)."""
    document = {
        "kinematics": {
            **{
                section: dict(zip(VALUES, values))
                for section, values in kinematics.sections.items()
            },
            "hash": digest,
        }
    }
    head = "".join(f"# {line}\n" for line in comments)
    return head + yaml.safe_dump(document, sort_keys=False, default_flow_style=False, width=1 << 16)


def offset_lines(kinematics: UrKinematics) -> list[str]:
    """One line per offset outside the six origins: what it is and what to do with it."""
    what = {
        "tool": "a tool (TCP) offset after wrist_3: set it as the TCP on the "
        "controller or in your tool's URDF",
        "base": "a base offset before shoulder_pan: put it into the <origin> "
        "that mounts the arm in your cell",
        "other": "a frame beside the arm: put it into your xacro by hand",
    }
    lines = []
    for offset in kinematics.offsets:
        T = offset.correction
        lines.append(
            f"NOT in the kinematics file: joint {offset.joint!r} changed by xyz "
            f"[{', '.join(repr(float(v) + 0.0) for v in T[:3, 3])}] m, rpy "
            f"[{', '.join(repr(float(v) + 0.0) for v in rpy_near(T[:3, :3], np.zeros(3)))}] rad "
            f"(in its child frame), {what[offset.where]}"
        )
    return lines


def read_ur_kinematics(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], str | None]:
    """A kinematics_params file: {section: origin (4, 4)} and its hash; a file of another format is
    a ModcalError saying what the format is."""
    where = str(path)
    try:
        document = load_yaml(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read UR kinematics file {where!r}: {err}") from None
    except yaml.YAMLError as err:
        raise ModcalError(
            f"{where}: not YAML ({' '.join(str(err).split())}); expected {LAYOUT}"
        ) from None
    section = document.get("kinematics") if isinstance(document, dict) else None
    if not isinstance(section, dict):
        keys = (
            ", ".join(map(str, document)) if isinstance(document, dict) else type(document).__name__
        )
        raise ModcalError(
            f"{where}: not a UR kinematics file (found {keys[:200]}); expected {LAYOUT}"
        )
    origins = {}
    for name, *_ in UR_CHAIN:
        entry = section.get(name)
        if not isinstance(entry, dict) or any(key not in entry for key in VALUES):
            raise ModcalError(
                f"{where}: not a UR kinematics file (kinematics.{name} lacks x, y, z, roll, pitch "
                f"or yaw); expected {LAYOUT}"
            )
        values = []
        for key in VALUES:
            value = entry[key]
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
            ):
                raise InvalidValueError(
                    f"{where}: kinematics.{name}.{key} = {value!r} is not a finite number"
                )
            values.append(float(value))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = rpy_to_matrix(np.array(values[3:])), values[:3]
        origins[name] = T
    digest = section.get("hash")
    return origins, None if digest is None else str(digest)


def disagreement(arm: UrArm, origins: dict[str, np.ndarray]) -> tuple[float, float]:
    """Largest difference (m, rad) between the URDF's six origins and a kinematics file's."""
    metres, radians = 0.0, 0.0
    for (section, *_), name in zip(UR_CHAIN, arm.joints):
        twist = log6(relative(arm.all_joints[name].origin, origins[section]))
        metres, radians = (
            max(metres, float(np.abs(twist[:3]).max())),
            max(radians, float(np.abs(twist[3:]).max())),
        )
    return metres, radians
