"""The xacro overlay: every joint's ``<origin>`` as YAML a user's own xacro reads with
``xacro.load_yaml``.

Layout (m, rad; URDF rpy, R = Rz(yaw) Ry(pitch) Rx(roll))::

    robot: NAME
    hash: calib_...          # the calibration's content hash (as in the report and --overlay)
    calibrated: [JOINT, ...] # the joints the calibration set
    joints:
      JOINT: {xyz: "x y z", rpy: "roll pitch yaw"}   # every top-level joint of the URDF

The values are strings ready for ``<origin xyz="${...}" rpy="${...}"/>``, each number exact
(``repr``): calibrated joints get their calibrated origin (rpy chosen nearest the URDF's own), the
others the URDF's values, so a xacro can take all its origins from the file.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml

from ..assembly.urdf_writer import fmt
from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from ..output.calibration import Calibration
from ..robot.model import KinematicModel
from ..robot.spatial import rpy_near, rpy_to_matrix
from ..yaml_files import load_yaml
from .ur_kinematics import urdf_joints

HEADER = (
    "# modcal_pin xacro overlay: the <origin> of every joint (m, rad; "
    "URDF rpy), exact; read it with\n"
    '#   <xacro:property name="calibration" value="${xacro.load_yaml(\'THIS_FILE.yaml\')}"/>\n'
    '#   <origin xyz="${calibration.joints.JOINT.xyz}" rpy="${calibration.joints.JOINT.rpy}"/>\n'
)


def xacro_overlay_yaml(model: KinematicModel, calibration: Calibration) -> str:
    """The overlay of ``calibration`` on ``model``'s URDF (see the module docstring); a calibration
    joint the URDF lacks is an UnknownNameError."""
    if model.source_urdf is None:
        raise ModcalError(f"{model.name}: a xacro overlay needs the robot as a URDF")
    joints = urdf_joints(model.source_urdf, model.source or model.name)
    unknown = [name for name in calibration.origins if name not in joints]
    if unknown:
        raise UnknownNameError(
            f"the calibration sets joints the robot {model.name!r} lacks: {', '.join(unknown)}"
        )
    entries = {}
    for name, joint in joints.items():
        T = np.asarray(calibration.origins.get(name, joint.origin))
        rpy = rpy_near(T[:3, :3], joint.rpy) if name in calibration.origins else joint.rpy
        entries[name] = {"xyz": fmt(T[:3, 3]), "rpy": fmt(rpy)}
    document = {
        "robot": model.name,
        "hash": calibration.hash,
        "calibrated": list(calibration.origins),
        "joints": entries,
    }
    return HEADER + yaml.safe_dump(
        document, sort_keys=False, default_flow_style=None, width=1 << 16
    )


def read_xacro_overlay(path: str | os.PathLike) -> Calibration:
    """The calibration a xacro overlay holds: the origins of its ``calibrated`` joints."""
    where = str(path)
    try:
        document = load_yaml(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ModcalError(
            f"cannot read xacro overlay {where!r}: {' '.join(str(err).split())}"
        ) from None
    if not (
        isinstance(document, dict)
        and isinstance(document.get("joints"), dict)
        and isinstance(document.get("calibrated"), list)
    ):
        raise ModcalError(f"{where}: not a modcal xacro overlay (keys 'joints' and 'calibrated')")
    origins = {}
    for name in document["calibrated"]:
        entry = document["joints"].get(name)
        if not isinstance(entry, dict):
            raise InvalidValueError(
                f"{where}: calibrated joint {name!r} has no entry under 'joints'"
            )
        try:
            xyz, rpy = (
                np.array([float(v) for v in str(entry[key]).split()]) for key in ("xyz", "rpy")
            )
        except (KeyError, ValueError):
            raise InvalidValueError(
                f"{where}: joints.{name} needs xyz and rpy, three numbers each"
            ) from None
        if xyz.shape != (3,) or rpy.shape != (3,) or not np.all(np.isfinite(np.r_[xyz, rpy])):
            raise InvalidValueError(
                f"{where}: joints.{name} needs xyz and rpy, three finite numbers each"
            )
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = rpy_to_matrix(rpy), xyz
        origins[str(name)] = T
    robot, digest = document.get("robot"), document.get("hash")
    return Calibration(
        origins, None if robot is None else str(robot), None if digest is None else str(digest)
    )
