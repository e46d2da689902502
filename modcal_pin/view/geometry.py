"""The robot's visual geometry for the view, and merged triangle meshes for many small things.

Visuals come from the robot's own URDF (meshes found through ``package://``, boxes, cylinders,
spheres) as :class:`Part` objects fixed to a named frame, so that any model with the same frames
(the nominal one, a calibrated one) can place them. Every mesh is kept as the triangles
Pinocchio/coal read from it, already scaled, because meshcat cannot recolour Collada files.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin
from lxml import etree

from ..exceptions import InvalidValueError, ModcalError, counted
from ..robot.model import KinematicModel
from ..robot.packages import resolve_uri
from .stand_ins import STAND_IN_RGBA, Stick, along, collision_visuals, stick_radius, sticks

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

log = logging.getLogger(__name__)

DEFAULT_RGBA = (0.62, 0.64, 0.68, 1.0)  # visuals without a URDF material


@dataclass(frozen=True, eq=False)
class Part:
    """One visual: a primitive or a triangle mesh at ``local`` (4, 4) in the body frame
    ``frame``."""

    name: str
    frame: tuple[str, object]  # (frame name, pin.FrameType)
    local: np.ndarray
    kind: str  # box | sphere | cylinder | mesh
    size: tuple[float, ...] = ()
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    corners: np.ndarray = field(
        default_factory=lambda: np.zeros((8, 3)), repr=False
    )  # (8, 3) local bounding box


def box_corners(lo: ArrayLike, hi: ArrayLike) -> np.ndarray:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array(
        [
            [(hi if i & 1 else lo)[0], (hi if i & 2 else lo)[1], (hi if i & 4 else lo)[2]]
            for i in range(8)
        ]
    )


def _package_names(uris) -> list[str]:
    return list(
        dict.fromkeys(
            u[len("package://") :].split("/", 1)[0] for u in uris if u.startswith("package://")
        )
    )


def _resolved_urdf(model: KinematicModel) -> tuple[str, tuple[str, ...], set[str]]:
    """The URDF text with every mesh URI made an absolute path and visuals whose mesh is missing
    removed, those links' primitive collisions added as visuals; the missing URIs; those links."""
    if model.source_urdf is None:
        raise InvalidValueError(
            "the robot was not loaded from a URDF, so there are no visuals to draw"
        )
    try:
        root = etree.fromstring(model.source_urdf.encode("utf-8"))
    except etree.XMLSyntaxError as err:
        raise InvalidValueError(f"the robot's URDF is not valid XML: {err}") from None
    base_dir = (
        str(Path(model.source).parent) if model.source and Path(model.source).is_file() else None
    )
    missing, bare = [], set()
    for visual in root.iter("visual"):  # no material: a neutral grey that shows on white
        if visual.find("material") is None:
            material = etree.SubElement(visual, "material", name="modcal_default_grey")
            etree.SubElement(material, "color", rgba=" ".join(map(repr, DEFAULT_RGBA)))
    for mesh in list(root.iter("mesh")):
        visual = next((a for a in mesh.iterancestors() if a.tag in ("visual", "collision")), None)
        if visual is None or visual.tag != "visual":
            continue
        uri = mesh.get("filename", "")
        path = resolve_uri(uri, model.package_dirs, base_dir)
        if path is None:
            missing.append(uri)
            if visual.getparent() is not None:
                bare.add(str(visual.getparent().get("name")))
                visual.getparent().remove(visual)
        else:
            mesh.set("filename", path)
    collision_visuals(root, bare)
    for element in list(root.iter("collision")):
        element.getparent().remove(element)  # only visuals (and the stand-ins above) are drawn
    if missing:
        packages = _package_names(missing)
        log.warning(
            "%s of %s not found (searched %s): drawn as cylinders between joint frames and their "
            "collision shapes; pass the folder that holds %s as "
            "package_dirs (modcal: --package-dir DIR)",
            counted(len(set(missing)), "mesh file"),
            counted(len(bare), "link"),
            ", ".join(model.package_dirs) or "no folders",
            "the package " + ", ".join(packages) if packages else "the meshes",
        )
    return etree.tostring(root, encoding="unicode"), tuple(dict.fromkeys(missing)), bare


def _stick_parts(pm: pin.Model, found: list[Stick]) -> list[Part]:
    """Cylinders (and a ball at each child joint) standing in for links whose meshes are missing."""
    radius = stick_radius(found)
    parts = []
    for k, stick in enumerate(found):
        if not pm.existFrame(stick.link, pin.FrameType.BODY):
            continue
        length = float(np.linalg.norm(stick.end))
        common: dict[str, Any] = dict(frame=(stick.link, pin.FrameType.BODY), rgba=STAND_IN_RGBA)
        parts.append(
            Part(
                name=f"{stick.link}_stand_in_{k}",
                local=along(stick.end),
                kind="cylinder",
                size=(radius, length),
                corners=box_corners([-radius, -radius, -length / 2], [radius, radius, length / 2]),
                **common,
            )
        )
        ball = np.eye(4)
        ball[:3, 3] = stick.end
        r = 1.3 * radius
        parts.append(
            Part(
                name=f"{stick.link}_stand_in_joint_{k}",
                local=ball,
                kind="sphere",
                size=(r,),
                corners=box_corners([-r] * 3, [r] * 3),
                **common,
            )
        )
    return parts


def robot_parts(model: KinematicModel) -> tuple[list[Part], tuple[str, ...]]:
    """The URDF visuals of the robot as parts (empty: draw a skeleton) and the missing mesh URIs.
    Links whose meshes are missing are drawn by stand-ins (:mod:`.stand_ins`)."""
    if not model.source_urdf:
        return [], ()
    text, missing, bare = _resolved_urdf(model)
    pm = model.pinocchio_model()
    try:
        gm = pin.buildGeomFromUrdfString(pm, text, pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError) as err:
        raise ModcalError(f"cannot load the robot's visual geometry: {err}") from None
    parts = [part for g in gm.geometryObjects if (part := _part(pm, g)) is not None]
    if bare:
        parts += _stick_parts(pm, sticks(etree.fromstring(text.encode("utf-8")), bare))
    return parts, missing


def _part(pm: pin.Model, g) -> Part | None:
    """One Pinocchio geometry object as a part placed in its frame (None, and a warning, if
    unsupported)."""
    frame = pm.frames[g.parentFrame]
    local = frame.placement.actInv(g.placement).homogeneous
    geo, rgba = g.geometry, tuple(float(c) for c in g.meshColor)
    common = dict(
        name=g.name.replace("/", "_"), frame=(frame.name, frame.type), local=local, rgba=rgba
    )
    if isinstance(geo, coal.Box):
        h = np.asarray(geo.halfSide, float)
        return Part(kind="box", size=tuple(2 * h), corners=box_corners(-h, h), **common)
    if isinstance(geo, coal.Sphere):
        r = float(geo.radius)
        return Part(kind="sphere", size=(r,), corners=box_corners([-r] * 3, [r] * 3), **common)
    if isinstance(geo, coal.Cylinder):
        r, half = float(geo.radius), float(geo.halfLength)
        return Part(
            kind="cylinder",
            size=(r, 2 * half),
            corners=box_corners([-r, -r, -half], [r, r, half]),
            **common,
        )
    if isinstance(geo, coal.BVHModelBase) and geo.num_tris > 0:
        vertices = np.asarray(geo.vertices(), dtype=float)  # already scaled by <mesh scale>
        faces = np.array(
            [[t[0], t[1], t[2]] for t in map(geo.tri_indices, range(geo.num_tris))], dtype=np.uint32
        )
        return Part(
            kind="mesh",
            vertices=vertices,
            faces=faces,
            corners=box_corners(vertices.min(0), vertices.max(0)),
            **common,
        )
    log.warning("visual %r (%s) is not drawn: unsupported geometry", g.name, type(geo).__name__)
    return None


def _kinematics(model: KinematicModel, values: np.ndarray) -> tuple[pin.Model, pin.Data]:
    pm = model.pinocchio_model()
    data = pm.createData()
    pin.forwardKinematics(pm, data, model.configurations(values)[0])
    pin.updateFramePlacements(pm, data)
    return pm, data


def part_poses(
    parts: Iterable[Part], model: KinematicModel, values: np.ndarray, role: str
) -> list[np.ndarray]:
    """World poses (4, 4) of the parts placed by ``model``'s kinematics (frames matched by name)."""
    pm, data = _kinematics(model, values)
    poses = []
    for part in parts:
        name, kind = part.frame
        if not pm.existFrame(name, kind):
            raise ModcalError(
                f"the {role} model has no frame {name!r}; nominal and calibrated models must "
                "describe the same robot"
            )
        poses.append(data.oMf[pm.getFrameId(name, kind)].homogeneous @ part.local)
    return poses


def skeleton(model: KinematicModel, values: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Segments (start, end) [m] from each joint to its children and to the measured frames."""
    pm, data = _kinematics(model, values)
    segments = [
        (data.oMi[pm.parents[j]].translation.copy(), data.oMi[j].translation.copy())
        for j in range(1, pm.njoints)
    ]
    for fid in model.frame_ids:
        segments.append(
            (
                data.oMi[pm.frames[fid].parentJoint].translation.copy(),
                data.oMf[fid].translation.copy(),
            )
        )
    return segments or [(np.zeros(3), np.zeros(3))]


# -- merged meshes for many small things ----------------------------------------------------------
def _icosphere() -> tuple[np.ndarray, np.ndarray]:
    t = (1 + 5**0.5) / 2
    v = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        dtype=float,
    )
    f = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ]
    )
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def sphere_mesh(centres: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    v, f = _icosphere()
    n = len(centres)
    vertices = (centres[:, None, :] + radius * v[None]).reshape(-1, 3)
    faces = (f[None] + (np.arange(n) * len(v))[:, None, None]).reshape(-1, 3)
    return vertices, faces


def tube_mesh(
    starts: np.ndarray, ends: np.ndarray, radius: float, sides: int = 8
) -> tuple[np.ndarray, np.ndarray]:
    """Closed prisms around the segments (one merged triangle mesh); zero-length segments are
    skipped."""
    vertices, faces, base = [], [], 0
    angle = 2 * np.pi * np.arange(sides) / sides
    k = np.arange(sides)
    ring = np.c_[k, (k + 1) % sides]
    for a, b in zip(starts, ends):
        axis = b - a
        length = np.linalg.norm(axis)
        if length < 1e-12:
            continue
        axis = axis / length
        u = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
        u /= np.linalg.norm(u)
        w = np.cross(axis, u)
        circle = radius * (np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * w)
        vertices.append(np.vstack([a + circle, b + circle, a, b]))
        lo, hi, ca, cb = base + ring, base + sides + ring, base + 2 * sides, base + 2 * sides + 1
        faces.append(
            np.vstack(
                [
                    np.c_[lo[:, 0], lo[:, 1], hi[:, 1]],
                    np.c_[lo[:, 0], hi[:, 1], hi[:, 0]],
                    np.c_[np.full(sides, ca), lo[:, 1], lo[:, 0]],
                    np.c_[np.full(sides, cb), hi[:, 0], hi[:, 1]],
                ]
            )
        )
        base += 2 * sides + 2
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.uint32)
    return np.vstack(vertices), np.vstack(faces)
