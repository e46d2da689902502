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

from .errors import ErrorGeometry, ErrorLayout
from .exceptions import ModcalError
from .model import KinematicModel
from .urdf import origin_attributes


def calibrated_origins(nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout) -> dict[str, np.ndarray]:
    """The new ``<origin>`` (4, 4) of every URDF joint the layout's blocks edit."""
    if not calibrated.rigid:
        raise ModcalError("a first-order (non-rigid) model cannot be written as URDF; calibrate with rigid updates")
    geometry = ErrorGeometry(nominal, layout)
    return {name: geometry.local_origin(calibrated, name) for name in geometry.edited_joints()}


def export_urdf(nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout) -> str:
    """The nominal URDF text with the calibrated joint origins written in."""
    if nominal.source_urdf is None:
        raise ModcalError("this model was not loaded from a URDF, so there is no URDF to write back into")
    origins = calibrated_origins(nominal, calibrated, layout)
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
    body = etree.tostring(tree, encoding="unicode")
    head = text.lstrip()
    declaration = head[:head.index("?>") + 2] + "\n" if head.startswith("<?xml") else ""
    return declaration + body + ("\n" if text.endswith("\n") else "")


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


def overlay_yaml(nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout) -> str:
    """A small YAML of the per-joint changes, UR-calibration style: for each edited joint its
    calibrated and nominal ``<origin>`` as x, y, z [m] and roll, pitch, yaw [rad] (URDF rpy)."""
    new = calibrated_origins(nominal, calibrated, layout)
    old = calibrated_origins(nominal, nominal, layout)
    document = {
        "robot": nominal.name,
        "hash": calibration_hash(new),
        "units": "m, rad; origin of each joint in its parent link (URDF <origin> xyz, rpy)",
        "kinematics": {name: _pose_entry(T) for name, T in new.items()},
        "nominal": {name: _pose_entry(T) for name, T in old.items()},
    }
    return "# modcal_pin calibration overlay\n" + yaml.safe_dump(document, sort_keys=False, default_flow_style=False)
