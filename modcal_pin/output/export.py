"""The calibrated URDF: the user's own URDF text with only the calibrated ``<origin>``s rewritten.

lxml validates the nominal file; the output is its text edited by position: only the ``xyz`` /
``rpy`` values of the calibrated joints' ``<origin>`` change (a missing attribute or ``<origin>`` is
added), every other byte stays. Each edited origin is the calibrated local origin (joint offsets
baked in, since Pinocchio and most consumers ignore ``<calibration>``), written exactly (``repr``).

Its ``rpy`` is, of all exact triples of the calibrated rotation (both branches, any whole turns,
the whole family at gimbal lock), the one nearest the nominal's as written in the file
(:func:`origin_rpy`, shared with the overlay), so a small correction reads small wherever an rpy
triple can express it. Near gimbal lock some small rotations have no triple near the nominal;
:func:`origin_rpy` flags those (:attr:`OriginRpy.far`) and gives the quaternion.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from lxml import etree

from ..assembly.urdf_writer import origin_attributes
from ..engine.error_geometry import ErrorGeometry
from ..engine.error_model import ErrorLayout
from ..exceptions import ModcalError
from ..robot.model import KinematicModel
from ..robot.spatial import matrix_to_quaternion, rpy_near, rpy_to_matrix
from .urdf_text import apply_edits, device_edit, origin_edits, scan, top_level_joints

UNCHANGED = (
    1e-12  # an origin whose calibrated value is this close (m, rad) to the nominal keeps its text
)
RPY_FAR_RAD = 0.1  # a written rpy farther than this (Euclidean norm) from the nominal's is flagged


def calibrated_origins(
    nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout
) -> dict[str, np.ndarray]:
    """The new ``<origin>`` (4, 4) of every URDF joint the layout's blocks edit."""
    if not calibrated.rigid:
        raise ModcalError(
            "a first-order (non-rigid) model cannot be written as URDF; calibrate with rigid "
            "updates"
        )
    geometry = ErrorGeometry(nominal, layout)
    return {name: geometry.local_origin(calibrated, name) for name in geometry.edited_joints()}


@dataclass(frozen=True)
class OriginRpy:
    """How one calibrated joint origin's rotation is written: ``nominal`` (3,) the nominal's roll,
    pitch, yaw [rad] (as in the URDF file), ``rpy`` (3,) the calibrated triple written (the exact
    one nearest ``nominal``), ``distance_rad`` = ``|rpy - nominal|`` (Euclidean norm),
    ``quaternion`` (4,) [qx, qy, qz, qw] (qw >= 0) of the calibrated rotation, ``changed``: whether
    the URDF writer rewrites this origin (False: it keeps the file's text)."""

    nominal: np.ndarray
    rpy: np.ndarray
    distance_rad: float
    quaternion: np.ndarray
    changed: bool

    @property
    def far(self) -> bool:
        """Even the nearest exact triple lies more than :data:`RPY_FAR_RAD` from the nominal's: a
        correction gimbal lock cannot express as a small rpy change (read the quaternion)."""
        return self.distance_rad > RPY_FAR_RAD

    def as_dict(self) -> dict[str, object]:
        return {
            "nominal_rpy": [float(v) for v in self.nominal],
            "rpy": [float(v) for v in self.rpy],
            "rpy_distance_rad": self.distance_rad,
            "rpy_far": self.far,
            "quaternion": [float(v) for v in self.quaternion],
            "changed": self.changed,
        }


def nominal_rpy(nominal: KinematicModel) -> dict[str, np.ndarray]:
    """The ``rpy`` (3,) written in the nominal URDF for each top-level joint (zeros when absent);
    joints whose ``rpy`` does not read as three numbers are left out."""
    if nominal.source_urdf is None:
        return {}
    try:
        robot = etree.fromstring(nominal.source_urdf.encode("utf-8"))
    except etree.XMLSyntaxError:
        return {}
    out = {}
    for joint in robot.iterchildren("joint"):
        origin = joint.find("origin")
        try:
            values = (
                [float(v) for v in (origin.get("rpy") or "0 0 0").split()]
                if origin is not None
                else [0.0] * 3
            )
        except ValueError:
            continue
        if len(values) == 3:
            out[joint.get("name")] = np.array(values)
    return out


def origin_rpy(
    nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout
) -> dict[str, OriginRpy]:
    """For every joint the layout edits, the rpy the calibrated URDF (and the overlay) writes: the
    exact triple nearest the nominal's (:func:`~modcal_pin.robot.spatial.rpy_near`), its distance
    from it and the quaternion. The nominal reference is the file's ``rpy`` when it reproduces the
    nominal origin (to 1e-9), else Pinocchio's reading of it."""
    new = calibrated_origins(nominal, calibrated, layout)
    old = calibrated_origins(nominal, nominal, layout)
    written = nominal_rpy(nominal)
    out = {}
    for name, T in new.items():
        R0 = old[name][:3, :3]
        reference = written.get(name)
        if reference is None or np.max(np.abs(rpy_to_matrix(reference) - R0)) > 1e-9:
            reference = np.array(pin.rpy.matrixToRpy(R0))
        rpy0 = rpy_near(R0, reference)
        rpy = rpy_near(T[:3, :3], rpy0)
        changed = not np.allclose(T, old[name], rtol=0.0, atol=UNCHANGED)
        out[name] = OriginRpy(
            rpy0, rpy, float(np.linalg.norm(rpy - rpy0)), matrix_to_quaternion(T[:3, :3]), changed
        )
    return out


def export_urdf(
    nominal: KinematicModel,
    calibrated: KinematicModel,
    layout: ErrorLayout,
    device_frame: np.ndarray | None = None,
    device_link: str = "device",
) -> str:
    """The nominal URDF text with the calibrated joint origins written in, every other byte kept (a
    calibration that leaves every origin where it was, to :data:`UNCHANGED`, returns the input
    text).

    With ``device_frame`` (T_device_base, 4x4, e.g. a calibration's ``registration.base``) the robot
    is placed in the measurement device's frame: a new root link ``device_link`` and a fixed joint
    ``<device_link>_to_<root>`` carrying that transform are inserted before ``</robot>``; nothing
    else changes."""
    if nominal.source_urdf is None:
        raise ModcalError(
            "this model was not loaded from a URDF, so there is no URDF to write back into"
        )
    rotations = origin_rpy(nominal, calibrated, layout)
    origins = {
        name: T
        for name, T in calibrated_origins(nominal, calibrated, layout).items()
        if rotations[name].changed
    }
    text = nominal.source_urdf
    robot = _parse(text, "cannot parse the nominal URDF for writing")
    joints = {j.get("name") for j in robot.iter("joint") if j.getparent() is robot}
    for name in origins:
        if name not in joints:
            raise ModcalError(
                f"calibrated joint {name!r} is not a <joint> of the URDF (a frame added outside "
                "the "
                "URDF cannot be written back)"
            )
    device = None if device_frame is None else _device_root(robot, device_link)
    if not origins and device is None:
        return text
    root = scan(text)
    tags = top_level_joints(text, root)
    edits = []
    attributes = {name: origin_attributes(T, rotations[name].rpy) for name, T in origins.items()}
    for name, values in attributes.items():
        if name not in tags:
            raise ModcalError(
                f"cannot find the <joint name={name!r}> start tag in the URDF text (its name uses "
                "an "
                "entity the text scanner does not resolve?); rename it plainly to export"
            )
        edits.extend(origin_edits(text, tags[name], values))
    if device is not None:
        edits.append(
            device_edit(
                text, root, device, origin_attributes(np.asarray(device_frame, dtype=float))
            )
        )
    out = apply_edits(text, edits)
    _check(out, attributes, device)
    return out


# -- lxml: validation and the device root's checks -------------------------------------------------
def _parse(text: str, what: str):
    parser = etree.XMLParser(remove_blank_text=False, remove_comments=False, strip_cdata=False)
    try:
        return etree.fromstring(text.encode("utf-8"), parser)
    except etree.XMLSyntaxError as err:
        raise ModcalError(f"{what}: {err}") from None


def _device_root(robot, name: str) -> tuple[str, str, str]:
    """(device link, its joint, the old root link) after checking the URDF has one root and no name
    clash."""
    links = [link.get("name") for link in robot.iter("link") if link.getparent() is robot]
    children = {child.get("link") for joint in robot.iter("joint") for child in joint.iter("child")}
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        raise ModcalError(
            f"the URDF has {len(roots)} root links ({roots}); placing it in the device frame needs "
            "one"
        )
    joint_name = f"{name}_to_{roots[0]}"
    taken = set(links) | {j.get("name") for j in robot.iter("joint")}
    if name in taken or joint_name in taken:
        raise ModcalError(
            f"the URDF already has a link or joint named {name!r} or {joint_name!r}; choose "
            "another "
            "name for the device link"
        )
    return name, joint_name, roots[0]


def _check(
    out: str, attributes: dict[str, dict[str, str]], device: tuple[str, str, str] | None
) -> None:
    """The edited text must parse and read back the values written (a guard on the text scanner)."""
    robot = _parse(out, "the edited URDF text does not parse (a modcal_pin bug; please report it)")
    joints = {j.get("name"): j for j in robot.iter("joint") if j.getparent() is robot}
    if device is not None and device[1] not in joints:
        raise ModcalError(
            "the edited URDF text lost the device joint (a modcal_pin bug; please report it)"
        )
    for name, values in attributes.items():
        origin = joints[name].find("origin") if name in joints else None
        if origin is None or any(origin.get(key) != value for key, value in values.items()):
            raise ModcalError(
                f"the edited URDF text does not read back joint {name!r}'s new origin (a "
                "modcal_pin "
                "bug; please report it)"
            )


# -- the hash --------------------------------------------------------------------------------------
def calibration_hash(origins: dict[str, np.ndarray]) -> str:
    """A content hash of calibrated origins: the same calibration always gets the same ``calib_...``
    name."""
    digest = hashlib.sha256()
    for name in sorted(origins):
        digest.update(name.encode("utf-8"))
        digest.update(np.ascontiguousarray(np.round(origins[name], 12), dtype="<f8").tobytes())
    return "calib_" + digest.hexdigest()[:16]
