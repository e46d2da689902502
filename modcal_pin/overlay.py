"""The calibration overlay: a small YAML of the per-joint origin changes, UR-calibration style.

Per edited joint the calibrated and the nominal ``<origin>`` as ``x, y, z`` [m], ``roll, pitch,
yaw`` [rad] (URDF rpy, chosen nearest the nominal's), ``quaternion: [qx, qy, qz, qw]``, and for the
calibrated one the ``correction``, the twist ``log6(T_nominal^-1 T_calibrated)`` in the joint frame.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import yaml
from lxml import etree

from .error_model import ErrorLayout
from .export import calibrated_origins, calibration_hash
from .model import KinematicModel
from .spatial import log6, matrix_to_quaternion, relative, rpy_near, rpy_to_matrix

TINY = 1e-15        # overlay numbers smaller than this in magnitude are written as 0.0


class _FlowList(list):
    """A list the overlay writes on one line: ``[a, b, c]``."""


class _OverlayDumper(yaml.SafeDumper):
    pass


_OverlayDumper.add_representer(
    _FlowList, lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True))


def _number(value) -> float:
    """A float for the overlay: exact (``repr``), with magnitudes below :data:`TINY` (and -0.0) as 0.0."""
    value = float(value)
    return 0.0 if abs(value) < TINY else value


def _pose_entry(T: np.ndarray, rpy: np.ndarray | None = None) -> dict[str, object]:
    """x, y, z [m], roll, pitch, yaw [rad] (``rpy``, or Pinocchio's) and quaternion [qx, qy, qz, qw] of T."""
    T = np.asarray(T, dtype=float)
    if rpy is None:
        rpy = pin.rpy.matrixToRpy(T[:3, :3])
    entry: dict[str, object] = dict(zip(("x", "y", "z", "roll", "pitch", "yaw"), map(_number, (*T[:3, 3], *rpy))))
    entry["quaternion"] = _FlowList(map(_number, matrix_to_quaternion(T[:3, :3])))
    return entry


def _urdf_rpy(nominal: KinematicModel) -> dict[str, np.ndarray]:
    """The ``rpy`` written in the nominal URDF for each top-level joint (zeros when absent)."""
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
            values = [float(v) for v in (origin.get("rpy") or "0 0 0").split()] if origin is not None else [0.0] * 3
        except ValueError:
            continue
        if len(values) == 3:
            out[joint.get("name")] = np.array(values)
    return out


def overlay_yaml(nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout,
                 registration: dict | None = None) -> str:
    """A small YAML of the per-joint changes, UR-calibration style. ``kinematics``: each edited joint's
    calibrated ``<origin>`` as x, y, z [m], roll, pitch, yaw [rad] (URDF rpy, R = Rz(yaw) Ry(pitch)
    Rx(roll); the exact triple nearest the nominal's, see :func:`~modcal_pin.spatial.rpy_near`),
    ``quaternion`` [qx, qy, qz, qw] (qw >= 0) and ``correction`` [dx, dy, dz, rx, ry, rz] =
    ``log6(T_nominal^-1 T_calibrated)`` in the joint frame; ``nominal``: the nominal origins likewise
    (no correction); ``registration`` ({"base": T_device_base, "markers": {key: T_frame_marker}}, 4x4)
    as poses. Magnitudes below :data:`TINY` are written as 0.0, other floats exactly."""
    new = calibrated_origins(nominal, calibrated, layout)
    old = calibrated_origins(nominal, nominal, layout)
    written = _urdf_rpy(nominal)
    kinematics: dict[str, dict[str, object]] = {}
    nominals: dict[str, dict[str, object]] = {}
    for name, T in new.items():
        T0 = old[name]
        reference = written.get(name)
        if reference is None or np.max(np.abs(rpy_to_matrix(reference) - T0[:3, :3])) > 1e-9:
            reference = pin.rpy.matrixToRpy(T0[:3, :3])
        rpy0 = rpy_near(T0[:3, :3], reference)
        nominals[name] = _pose_entry(T0, rpy0)
        kinematics[name] = _pose_entry(T, rpy_near(T[:3, :3], rpy0))
        kinematics[name]["correction"] = _FlowList(map(_number, log6(relative(T0, T))))
    document = {
        "robot": nominal.name,
        "hash": calibration_hash(new),
        "units": "m, rad; origin of each joint in its parent link (URDF <origin> xyz, rpy: R = Rz(yaw) Ry(pitch) "
                 "Rx(roll)); quaternion [qx, qy, qz, qw]; correction [dx, dy, dz, rx, ry, rz] = "
                 "log6(T_nominal^-1 T_calibrated) in the joint frame",
        "kinematics": kinematics,
        "nominal": nominals,
    }
    if registration is not None:
        document["registration"] = {
            "device_frame": _pose_entry(np.asarray(registration["base"])),
            "markers": {key: _pose_entry(np.asarray(T)) for key, T in registration["markers"].items()},
        }
    return "# modcal_pin calibration overlay\n" + yaml.dump(document, Dumper=_OverlayDumper, sort_keys=False,
                                                              default_flow_style=False, width=1 << 16)
