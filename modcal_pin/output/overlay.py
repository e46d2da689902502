"""The calibration overlay: a small YAML of the per-joint origin changes, UR-calibration style.

Per edited joint the calibrated and the nominal ``<origin>`` as ``x, y, z`` [m], ``roll, pitch,
yaw`` [rad] (URDF rpy, chosen nearest the nominal's), ``quaternion: [qx, qy, qz, qw]``, and for the
calibrated one the ``correction``, the twist ``log6(T_nominal^-1 T_calibrated)`` in the joint frame.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import yaml

from ..engine.error_model import ErrorLayout
from ..robot.model import KinematicModel
from ..robot.spatial import log6, matrix_to_quaternion, relative
from .export import calibrated_origins, calibration_hash, origin_rpy

TINY = 1e-15  # overlay numbers smaller than this in magnitude are written as 0.0


class _FlowList(list):
    """A list the overlay writes on one line: ``[a, b, c]``."""


class _OverlayDumper(yaml.SafeDumper):
    pass


_OverlayDumper.add_representer(
    _FlowList,
    lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True),
)


def _number(value) -> float:
    """A float for the overlay: exact (``repr``), with magnitudes below :data:`TINY` (and -0.0) as
    0.0."""
    value = float(value)
    return 0.0 if abs(value) < TINY else value


def _pose_entry(T: np.ndarray, rpy: np.ndarray | None = None) -> dict[str, object]:
    """x, y, z [m], roll, pitch, yaw [rad] (``rpy``, or Pinocchio's) and quaternion [qx, qy, qz, qw]
    of T."""
    T = np.asarray(T, dtype=float)
    if rpy is None:
        rpy = pin.rpy.matrixToRpy(T[:3, :3])
    entry: dict[str, object] = dict(
        zip(("x", "y", "z", "roll", "pitch", "yaw"), map(_number, (*T[:3, 3], *rpy)))
    )
    entry["quaternion"] = _FlowList(map(_number, matrix_to_quaternion(T[:3, :3])))
    return entry


def overlay_yaml(
    nominal: KinematicModel,
    calibrated: KinematicModel,
    layout: ErrorLayout,
    registration: dict | None = None,
    compliance: dict | None = None,
) -> str:
    """A small YAML of the per-joint changes, UR-calibration style. ``kinematics``: each edited
    joint's calibrated ``<origin>`` as x, y, z [m], roll, pitch, yaw [rad] (URDF rpy, R = Rz(yaw)
    Ry(pitch) Rx(roll); the exact triple nearest the nominal's, as in the calibrated URDF: see
    :func:`~modcal_pin.output.export.origin_rpy`), ``quaternion`` [qx, qy, qz, qw] (qw >= 0) and
    ``correction`` [dx, dy, dz, rx, ry, rz] = ``log6(T_nominal^-1 T_calibrated)`` in the joint
    frame; ``nominal``: the nominal origins likewise (no correction); ``registration`` ({"base":
    T_device_base, "markers": {key: T_frame_marker}}, 4x4) as poses; ``compliance``: the joint
    compliances as the report gives them ({payload_frame, joints: {joint: c}, std, ...}, rad/(N m)
    or m/N; :func:`~modcal_pin.output.report.compliance_dict`). Magnitudes below
    :data:`TINY` are written as 0.0, other floats exactly."""
    new = calibrated_origins(nominal, calibrated, layout)
    old = calibrated_origins(nominal, nominal, layout)
    rotations = origin_rpy(nominal, calibrated, layout)  # the rpy the calibrated URDF writes too
    kinematics: dict[str, dict[str, object]] = {}
    nominals: dict[str, dict[str, object]] = {}
    for name, T in new.items():
        T0 = old[name]
        nominals[name] = _pose_entry(T0, rotations[name].nominal)
        kinematics[name] = _pose_entry(T, rotations[name].rpy)
        kinematics[name]["correction"] = _FlowList(map(_number, log6(relative(T0, T))))
    document = {
        "robot": nominal.name,
        "hash": calibration_hash(new),
        "units": "m, rad; origin of each joint in its parent link (URDF <origin> xyz, rpy: R = "
        "Rz(yaw) Ry(pitch) Rx(roll)); quaternion [qx, qy, qz, qw]; correction [dx, dy, dz, rx, ry, "
        "rz] = log6(T_nominal^-1 T_calibrated) in the joint frame",
        "kinematics": kinematics,
        "nominal": nominals,
    }
    if compliance is not None:
        document["compliance"] = {
            **compliance,
            "units": "rad/(N m) (m/N for prismatic joints): each joint bends by -c tau under its "
            "gravity torque tau; the origins above are the unloaded geometry",
        }
    if registration is not None:
        document["registration"] = {
            "device_frame": _pose_entry(np.asarray(registration["base"])),
            "markers": {
                key: _pose_entry(np.asarray(T)) for key, T in registration["markers"].items()
            },
        }
    return "# modcal_pin calibration overlay\n" + yaml.dump(
        document, Dumper=_OverlayDumper, sort_keys=False, default_flow_style=False, width=1 << 16
    )
