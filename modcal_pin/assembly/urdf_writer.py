"""Writing new URDF documents from a kinematic tree description (links, joints, simple geometry).

Used by the AIM compiler and for robots given as dyad chains (the paper's examples). Lengths in
metres; ``origin`` is the 4x4 transform parent link -> joint frame (= child link frame) at zero
joint value; floats are written with ``repr`` so nothing is lost.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from lxml import etree

from ..exceptions import InvalidValueError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


def fmt(values: ArrayLike) -> str:
    """Space-separated floats, exact (``repr``); negative zero written as 0."""
    return " ".join(repr(float(v) + 0.0) for v in np.atleast_1d(values))


def origin_attributes(T: np.ndarray, rpy: np.ndarray | None = None) -> dict[str, str]:
    """``xyz`` and ``rpy`` attribute strings of a rigid transform (4, 4); ``rpy`` (3,) [rad], an
    exact triple of T's rotation chosen by the caller, or Pinocchio's ``matrixToRpy``."""
    T = np.asarray(T, dtype=float)
    return {
        "xyz": fmt(T[:3, 3]),
        "rpy": fmt(pin.rpy.matrixToRpy(T[:3, :3]) if rpy is None else rpy),
    }


@dataclass(frozen=True)
class Shape:
    """A visual/collision shape: ``kind`` box (size = x, y, z), cylinder (radius, length), sphere
    (radius) or mesh (size = the scale x, y, z of the ``mesh`` file, a path or URI), placed by
    ``origin`` (4, 4) in the link frame, with an RGBA colour."""

    kind: str
    size: tuple[float, ...]
    origin: np.ndarray = field(default_factory=lambda: np.eye(4))
    rgba: tuple[float, ...] = (0.7, 0.7, 0.7, 1.0)
    mesh: str = ""


@dataclass(frozen=True)
class Inertial:
    """Mass [kg], centre of mass [m] in the link frame, inertia [kg m^2] about the COM (3, 3)."""

    mass: float
    com: tuple[float, ...] = (0.0, 0.0, 0.0)
    inertia: np.ndarray = field(default_factory=lambda: np.eye(3) * 1e-3)


@dataclass(frozen=True)
class LinkSpec:
    """A URDF link: ``shapes`` are its visuals and, unless ``collisions`` is given, its
    collision shapes too."""

    name: str
    shapes: tuple[Shape, ...] = ()
    inertial: Inertial | None = None
    collisions: tuple[Shape, ...] | None = None


@dataclass(frozen=True)
class JointSpec:
    """A URDF joint; ``axis`` is the unit axis in the joint frame; limits in rad or m."""

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: tuple[float, ...] = (0.0, 0.0, 1.0)
    lower: float = -np.pi
    upper: float = np.pi
    effort: float = 100.0
    velocity: float = 1.0


def _shape_element(parent, tag: str, shape: Shape, material: str | None):
    element = etree.SubElement(parent, tag)
    etree.SubElement(element, "origin", origin_attributes(shape.origin))
    geometry = etree.SubElement(element, "geometry")
    if shape.kind == "box":
        etree.SubElement(geometry, "box", size=fmt(shape.size))
    elif shape.kind == "cylinder":
        etree.SubElement(
            geometry,
            "cylinder",
            radius=repr(float(shape.size[0])),
            length=repr(float(shape.size[1])),
        )
    elif shape.kind == "sphere":
        etree.SubElement(geometry, "sphere", radius=repr(float(shape.size[0])))
    elif shape.kind == "mesh":
        etree.SubElement(geometry, "mesh", filename=shape.mesh, scale=fmt(shape.size))
    else:
        raise InvalidValueError(f"shape kind {shape.kind!r}; allowed: box, cylinder, sphere, mesh")
    if material is not None:
        mat = etree.SubElement(element, "material", name=material)
        etree.SubElement(mat, "color", rgba=fmt(shape.rgba))


# the attributes of a URDF <inertia> and their (row, column) in the inertia matrix
INERTIA_ENTRIES = (
    ("ixx", 0, 0),
    ("ixy", 0, 1),
    ("ixz", 0, 2),
    ("iyy", 1, 1),
    ("iyz", 1, 2),
    ("izz", 2, 2),
)


def _inertial_element(element: etree._Element, inertial: Inertial) -> None:
    """The ``<inertial>`` of a link: centre of mass, mass [kg] and the inertia's six entries."""
    child = etree.SubElement(element, "inertial")
    etree.SubElement(child, "origin", xyz=fmt(inertial.com), rpy="0.0 0.0 0.0")
    etree.SubElement(child, "mass", value=repr(float(inertial.mass)))
    inertia = np.asarray(inertial.inertia, dtype=float)
    entries = {name: repr(float(inertia[r, c]) + 0.0) for name, r, c in INERTIA_ENTRIES}
    etree.SubElement(child, "inertia", **entries)


def urdf_document(
    robot_name: str,
    links: Iterable[LinkSpec],
    joints: Iterable[JointSpec],
    comment: str | None = None,
) -> str:
    """URDF text for the given links and joints (names must be unique; the tree is not checked
    here)."""
    robot = etree.Element("robot", name=robot_name)
    if comment:
        robot.append(etree.Comment(f" {comment} "))
    for link in links:
        element = etree.SubElement(robot, "link", name=link.name)
        if link.inertial is not None:
            _inertial_element(element, link.inertial)
        for k, shape in enumerate(link.shapes):
            _shape_element(element, "visual", shape, f"{link.name}_material_{k}")
        for shape in link.shapes if link.collisions is None else link.collisions:
            _shape_element(element, "collision", shape, None)
    for joint in joints:
        if joint.type not in JOINT_TYPES:
            raise InvalidValueError(
                f"joint {joint.name!r} has type {joint.type!r}; allowed: {JOINT_TYPES}"
            )
        element = etree.SubElement(robot, "joint", name=joint.name, type=joint.type)
        etree.SubElement(element, "origin", origin_attributes(joint.origin))
        etree.SubElement(element, "parent", link=joint.parent)
        etree.SubElement(element, "child", link=joint.child)
        if joint.type != "fixed":
            etree.SubElement(element, "axis", xyz=fmt(joint.axis))
        if joint.type in ("revolute", "prismatic"):
            etree.SubElement(
                element,
                "limit",
                lower=repr(float(joint.lower)),
                upper=repr(float(joint.upper)),
                effort=repr(float(joint.effort)),
                velocity=repr(float(joint.velocity)),
            )
    etree.indent(robot, space="  ")
    return etree.tostring(robot, xml_declaration=True, encoding="utf-8", pretty_print=True).decode(
        "utf-8"
    )


def chain_urdf(
    placements: ArrayLike,
    twists: ArrayLike,
    robot_name: str = "chain",
    limits: Sequence[tuple[float, float]] | None = None,
) -> str:
    """URDF of a serial dyad chain ``T_0n = T_01(0) Exp(s_1 q_1) ... T_{n-1,n}(0) Exp(s_n q_n)``.

    ``placements``: n transforms (4, 4) [m]; ``twists``: n 6-vectors (v, w) in the child frame;
    a zero twist makes a fixed (virtual) joint, a pure rotation a revolute joint about ``w`` through
    the child origin, a pure translation a prismatic joint along ``v``. Links are ``link0..linkn``
    and joints ``joint1..jointn``. ``limits``: optional (lower, upper) per joint.
    """
    placements = np.asarray(placements, dtype=float)
    twists = np.asarray(twists, dtype=float)
    if (
        placements.ndim != 3
        or placements.shape[1:] != (4, 4)
        or twists.shape != (len(placements), 6)
    ):
        raise InvalidValueError(
            f"chain needs n placements (n, 4, 4) and n twists (n, 6); got "
            f"{placements.shape} and {twists.shape}"
        )
    links = [LinkSpec(f"link{i}") for i in range(len(placements) + 1)]
    joints = []
    for i, (T, s) in enumerate(zip(placements, twists), start=1):
        v, w = s[:3], s[3:]
        if not np.any(s):
            kind, axis, lim = "fixed", (0.0, 0.0, 1.0), (0.0, 0.0)
        elif np.any(w) and not np.any(v):
            kind, axis, lim = "revolute", tuple(w / np.linalg.norm(w)), (-np.pi, np.pi)
        elif np.any(v) and not np.any(w):
            kind, axis, lim = "prismatic", tuple(v / np.linalg.norm(v)), (0.0, 0.2)
        else:
            raise InvalidValueError(
                f"twist {i} = {s.tolist()} is neither a rotation through the child origin "
                "nor a translation; only revolute, prismatic and fixed dyads are supported"
            )
        if limits is not None:
            lim = limits[i - 1]
        joints.append(
            JointSpec(f"joint{i}", kind, f"link{i - 1}", f"link{i}", T, axis, lim[0], lim[1])
        )
    return urdf_document(robot_name, links, joints)
