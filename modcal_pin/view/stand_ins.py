"""What the view draws for links whose meshes cannot be found: their collision primitives, and
cylinders from the link's frame to each child joint's frame, so that a robot is always drawn.

Works on the URDF's XML (lxml elements) before Pinocchio reads its visuals. A stick lies in its
link's frame from the origin to the child joint's ``<origin xyz>`` [m] (for a prismatic joint: at
zero travel), so any model with the same frames (nominal, calibrated) places it.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from lxml import etree

PRIMITIVES = ("box", "cylinder", "sphere")
STAND_IN_RGBA = (0.42, 0.44, 0.48, 1.0)  # a mid grey, darker than the default visual grey


@dataclass(frozen=True)
class Stick:
    """A cylinder in ``link``'s frame from its origin to ``end`` (3,) [m]."""

    link: str
    end: np.ndarray


def _xyz(element) -> np.ndarray:
    origin = element.find("origin")
    text = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        return np.zeros(3)
    return values if values.shape == (3,) and np.all(np.isfinite(values)) else np.zeros(3)


def collision_visuals(root: etree._Element, links: set[str]) -> int:
    """Add a grey ``<visual>`` copy of every primitive ``<collision>`` of ``links``; how many were
    added."""
    added = 0
    for link in root.iter("link"):
        if link.get("name") not in links:
            continue
        for collision in list(link.iter("collision")):
            geometry = collision.find("geometry")
            if geometry is None or not any(geometry.find(kind) is not None for kind in PRIMITIVES):
                continue
            visual = copy.deepcopy(collision)
            visual.tag = "visual"
            for material in visual.findall("material"):
                visual.remove(material)
            material = visual.makeelement("material", {"name": "modcal_stand_in"})
            material.append(
                material.makeelement("color", {"rgba": " ".join(map(repr, STAND_IN_RGBA))})
            )
            visual.append(material)
            link.append(visual)
            added += 1
    return added


def sticks(root: etree._Element, links: set[str]) -> list[Stick]:
    """A stick from each of ``links`` to every child joint's frame (zero-length ones left out)."""
    out = []
    for joint in root.iter("joint"):
        parent = joint.find("parent")
        link = parent.get("link") if parent is not None else None
        end = _xyz(joint)
        if link in links and np.linalg.norm(end) > 1e-6:
            out.append(Stick(str(link), end))
    return out


def stick_radius(found: list[Stick]) -> float:
    """A radius [m] in proportion to the links: 8 % of the median stick, within 4-30 mm."""
    lengths = [float(np.linalg.norm(s.end)) for s in found]
    return float(np.clip(0.08 * np.median(lengths), 0.004, 0.03)) if lengths else 0.01


def along(end: np.ndarray) -> np.ndarray:
    """The pose (4, 4) of a URDF cylinder (axis z) centred on the segment from the origin to
    ``end``."""
    length = float(np.linalg.norm(end))
    z = end / length
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = end / 2
    return T
