"""The calibrated URDF: the user's own URDF text with only the calibrated ``<origin>``s rewritten.

The nominal file is edited in place with lxml: comments, mesh URIs, ``<transmission>``,
``<gazebo>``, ``<mimic>``, unknown tags and attribute order are kept. Each edited origin is the
calibrated local origin (joint offsets baked in, since Pinocchio and most consumers ignore
``<calibration>``), written with ``repr`` so that nothing is lost.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pinocchio as pin
import yaml
from lxml import etree

from .error_model import ErrorGeometry, ErrorLayout
from .exceptions import ModcalError
from .model import KinematicModel
from .assembly.urdf_writer import origin_attributes


UNCHANGED = 1e-12   # an origin whose calibrated value is this close (m, rad) to the nominal keeps its text


def calibrated_origins(nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout) -> dict[str, np.ndarray]:
    """The new ``<origin>`` (4, 4) of every URDF joint the layout's blocks edit."""
    if not calibrated.rigid:
        raise ModcalError("a first-order (non-rigid) model cannot be written as URDF; calibrate with rigid updates")
    geometry = ErrorGeometry(nominal, layout)
    return {name: geometry.local_origin(calibrated, name) for name in geometry.edited_joints()}


def export_urdf(nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout,
                device_frame: np.ndarray | None = None, device_link: str = "device") -> str:
    """The nominal URDF text with the calibrated joint origins written in (origins the calibration
    left where they were, to :data:`UNCHANGED`, keep their text).

    With ``device_frame`` (T_device_base, 4x4, e.g. a calibration's ``registration.base``) the robot
    is placed in the measurement device's frame: a new root link ``device_link`` and a fixed joint
    ``<device_link>_to_<root>`` carrying that transform are added; nothing else changes."""
    if nominal.source_urdf is None:
        raise ModcalError("this model was not loaded from a URDF, so there is no URDF to write back into")
    origins = calibrated_origins(nominal, calibrated, layout)
    unchanged = calibrated_origins(nominal, nominal, layout)
    origins = {name: T for name, T in origins.items() if not np.allclose(T, unchanged[name], rtol=0.0, atol=UNCHANGED)}
    text = nominal.source_urdf
    parser = etree.XMLParser(remove_blank_text=False, remove_comments=False, strip_cdata=False)
    try:
        tree = etree.ElementTree(etree.fromstring(text.encode("utf-8"), parser))
    except etree.XMLSyntaxError as err:
        raise ModcalError(f"cannot parse the nominal URDF for writing: {err}") from None
    robot = tree.getroot()
    joints = {j.get("name"): j for j in robot.iter("joint") if j.getparent() is robot}
    for name, T in origins.items():
        joint = joints.get(name)
        if joint is None:
            raise ModcalError(f"calibrated joint {name!r} is not a <joint> of the URDF (a frame added outside the "
                              "URDF cannot be written back)")
        origin = joint.find("origin")
        if origin is None:
            origin = etree.Element("origin")
            origin.tail = joint.text
            joint.insert(0, origin)
        attributes = origin_attributes(T)
        for key in ("xyz", "rpy"):
            origin.set(key, attributes[key])
    if device_frame is not None:
        _add_device_root(robot, np.asarray(device_frame, dtype=float), device_link)
    body = etree.tostring(tree, encoding="unicode")
    head = text.lstrip()
    declaration = head[:head.index("?>") + 2] + "\n" if head.startswith("<?xml") else ""
    return declaration + body + ("\n" if text.endswith("\n") else "")


def _add_device_root(robot, T_device_base: np.ndarray, name: str) -> None:
    """Add link ``name`` as the new root, with a fixed joint placing the old root at ``T_device_base``."""
    links = [link.get("name") for link in robot.iter("link") if link.getparent() is robot]
    children = {child.get("link") for joint in robot.iter("joint") for child in joint.iter("child")}
    roots = [link for link in links if link not in children]
    joint_name = f"{name}_to_{roots[0]}" if len(roots) == 1 else None
    if joint_name is None:
        raise ModcalError(f"the URDF has {len(roots)} root links ({roots}); placing it in the device frame needs one")
    taken = set(links) | {j.get("name") for j in robot.iter("joint")}
    if name in taken or joint_name in taken:
        raise ModcalError(f"the URDF already has a link or joint named {name!r} or {joint_name!r}; choose another "
                          "name for the device link")
    indent = robot.text if robot.text and not robot.text.strip() else "\n  "
    link = etree.SubElement(robot, "link", name=name)
    joint = etree.SubElement(robot, "joint", name=joint_name, type="fixed")
    etree.SubElement(joint, "parent", link=name)
    etree.SubElement(joint, "child", link=roots[0])
    etree.SubElement(joint, "origin", **origin_attributes(T_device_base))
    last = link.getprevious()
    closing = last.tail if last is not None and last.tail is not None else "\n"
    if last is not None:
        last.tail = indent
    link.tail, joint.tail = indent, closing


def calibration_hash(origins: dict[str, np.ndarray]) -> str:
    """A content hash of calibrated origins: the same calibration always gets the same ``calib_...`` name."""
    digest = hashlib.sha256()
    for name in sorted(origins):
        digest.update(name.encode("utf-8"))
        digest.update(np.ascontiguousarray(np.round(origins[name], 12), dtype="<f8").tobytes())
    return "calib_" + digest.hexdigest()[:16]


def _pose_entry(T: np.ndarray) -> dict[str, float]:
    roll, pitch, yaw = (float(v) for v in pin.rpy.matrixToRpy(T[:3, :3]))
    x, y, z = (float(v) for v in T[:3, 3])
    return {"x": x, "y": y, "z": z, "roll": roll, "pitch": pitch, "yaw": yaw}


def overlay_yaml(nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout,
                 registration: dict | None = None) -> str:
    """A small YAML of the per-joint changes, UR-calibration style: for each edited joint its
    calibrated and nominal ``<origin>`` as x, y, z [m] and roll, pitch, yaw [rad] (URDF rpy).
    ``registration`` ({"base": T_device_base, "markers": {key: T_frame_marker}}, 4x4 arrays) is
    written beside them in the same form."""
    new = calibrated_origins(nominal, calibrated, layout)
    old = calibrated_origins(nominal, nominal, layout)
    document = {
        "robot": nominal.name,
        "hash": calibration_hash(new),
        "units": "m, rad; origin of each joint in its parent link (URDF <origin> xyz, rpy)",
        "kinematics": {name: _pose_entry(T) for name, T in new.items()},
        "nominal": {name: _pose_entry(T) for name, T in old.items()},
    }
    if registration is not None:
        document["registration"] = {
            "device_frame": _pose_entry(np.asarray(registration["base"])),
            "markers": {key: _pose_entry(np.asarray(T)) for key, T in registration["markers"].items()},
        }
    return "# modcal_pin calibration overlay\n" + yaml.safe_dump(document, sort_keys=False, default_flow_style=False)
