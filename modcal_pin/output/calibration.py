"""A calibration as a value, for Pinocchio users: calibrated URDF origins, made or read from a file.

modcal_pin calibrates URDF ``<origin>``s. A :class:`Calibration` holds the calibrated local
origin (4, 4) of every URDF joint a calibration edited, each in its parent link's frame, joint
offsets baked in, registration (device frame, markers) left out. It comes from a
:class:`~modcal_pin.engine.result.CalibrationResult` (:func:`calibration_of`) or from the files
``modcal calibrate`` writes (:func:`load_calibration`: the ``--report`` JSON or the ``--overlay``
YAML). :func:`~modcal_pin.output.calibrated_models.apply_calibration` puts it into a ``pin.Model``
(and its geometry models) the user built from the nominal URDF. Reading a calibration loads no
solver.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np
import yaml

from ..engine.compliance import JointCompliances
from ..engine.error_model import ErrorLayout
from ..exceptions import InvalidValueError, ModcalError
from ..robot.model import KinematicModel
from ..robot.spatial import matrix_to_quaternion, quaternion_to_matrix, rpy_to_matrix
from ..yaml_files import load_yaml
from .export import calibrated_origins, calibration_hash

if TYPE_CHECKING:
    from ..engine.result import CalibrationResult

__all__ = [
    "Calibration",
    "calibration_between",
    "calibration_of",
    "load_calibration",
    "origin_entry",
]

RIGID_TOLERANCE = 1e-9  # |R^T R - I| and |bottom row - (0, 0, 0, 1)| allowed in a calibrated origin
UNIT_TOLERANCE = (
    1e-6  # | |q| - 1 | allowed in a quaternion read from a file (it is then normalised)
)
AGREEMENT_TOLERANCE = (
    1e-9  # a report entry's quaternion and matrix must give the same rotation to this
)


def joint_hint(names: Iterable[str], limit: int = 8) -> str:
    """Up to ``limit`` names, comma-separated, and how many more there are."""
    names = list(names)
    return ", ".join(names[:limit]) + (
        f", ... ({len(names) - limit} more)" if len(names) > limit else ""
    )


def _check_origin(T, where: str) -> np.ndarray:
    """A read-only (4, 4) rigid transform, or an InvalidValueError saying ``where`` it came from."""
    try:
        T = np.array(T, dtype=float)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{where}: an origin must be a 4x4 matrix of numbers") from None
    if T.shape != (4, 4):
        raise InvalidValueError(f"{where}: an origin must be a 4x4 matrix; got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InvalidValueError(f"{where}: the origin contains NaN or infinity")
    R = T[:3, :3]
    if (
        np.abs(R.T @ R - np.eye(3)).max() > RIGID_TOLERANCE
        or np.linalg.det(R) < 0
        or np.abs(T[3] - (0.0, 0.0, 0.0, 1.0)).max() > RIGID_TOLERANCE
    ):
        raise InvalidValueError(
            f"{where}: the origin is not a rigid transform (its rotation block must be "
            "orthonormal with determinant +1 and its last row 0 0 0 1)"
        )
    T.setflags(write=False)
    return T


def origin_entry(T: np.ndarray) -> dict:
    """JSON-ready form of an origin: ``xyz`` [m], ``quaternion`` (qx, qy, qz, qw; qw >= 0) and the
    exact ``matrix`` (4x4 nested lists); :func:`load_calibration` reads it back."""
    T = np.asarray(T, dtype=float)
    return {
        "xyz": T[:3, 3].tolist(),
        "quaternion": matrix_to_quaternion(T[:3, :3]).tolist(),
        "matrix": T.tolist(),
    }


@dataclass(frozen=True, eq=False)
class Calibration:
    """Calibrated URDF origins: ``origins`` {URDF joint name: (4, 4) local ``<origin>`` in its
    parent link's frame} (read-only), ``robot`` the robot's name and ``hash`` the calibration's
    content hash of the origins (``calib_...``, as in the overlay and report), either None when
    unknown; ``compliance``: the joint compliances, when it has them (the origins are then the
    unloaded geometry; :func:`~modcal_pin.output.deflection.deflector` bends a configuration).
    Metres."""

    origins: Mapping[str, np.ndarray]
    robot: str | None = None
    hash: str | None = None
    compliance: JointCompliances | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.origins, Mapping):
            raise InvalidValueError(
                f"calibration origins must be a mapping {{joint name: 4x4 origin}}; got a "
                f"{type(self.origins).__name__}"
            )
        origins = {}
        for name, T in self.origins.items():
            if not (isinstance(name, str) and name):
                raise InvalidValueError(
                    f"calibration joint names must be non-empty strings; got {name!r}"
                )
            origins[name] = _check_origin(T, f"calibrated origin of joint {name!r}")
        for field_name in ("robot", "hash"):
            value = getattr(self, field_name)
            if value is not None and not isinstance(value, str):
                raise InvalidValueError(
                    f"calibration {field_name} must be a string or None; got {value!r}"
                )
        if self.compliance is not None and not isinstance(self.compliance, JointCompliances):
            raise InvalidValueError(
                f"calibration compliance must be a JointCompliances; got {self.compliance!r}"
            )
        object.__setattr__(self, "origins", MappingProxyType(origins))

    @property
    def joints(self) -> tuple[str, ...]:
        """The URDF joints whose origins this calibration sets."""
        return tuple(self.origins)

    def as_dict(self) -> dict:
        """{joint: :func:`origin_entry`}, the report's ``calibrated_origins`` section."""
        return {name: origin_entry(T) for name, T in self.origins.items()}

    def __repr__(self) -> str:
        return f"Calibration(robot={self.robot!r}, hash={self.hash!r}, joints={list(self.origins)})"


def calibration_between(
    nominal: KinematicModel, calibrated: KinematicModel, layout: ErrorLayout
) -> Calibration:
    """The calibration that turns ``nominal`` into ``calibrated``: the local origins of every URDF
    joint the robot blocks of ``layout`` edit (registration blocks edit none)."""
    origins = calibrated_origins(nominal, calibrated, layout)
    return Calibration(origins, nominal.name, calibration_hash(origins))


def calibration_of(result: CalibrationResult) -> Calibration:
    """The calibration an identification found (all joints its layout edits, changed or not)."""
    # imported here: a result exists only once the solver ran, and applying a calibration read
    # from a file must not load the solver stack
    from ..engine.result import CalibrationResult

    if not isinstance(result, CalibrationResult):
        raise InvalidValueError(
            f"calibration_of needs a CalibrationResult (from identify); got a "
            f"{type(result).__name__}"
        )
    found = calibration_between(result.fit.nominal, result.fit.calibrated, result.fit.layout)
    return replace(found, compliance=result.fit.compliances)


def as_calibration(calibration: Calibration | str | os.PathLike, needed_by: str) -> Calibration:
    """``calibration`` itself, or the one :func:`load_calibration` reads from its path; anything
    else is an error naming ``needed_by``, the function that needs it."""
    if isinstance(calibration, (str, os.PathLike)):
        calibration = load_calibration(calibration)
    if not isinstance(calibration, Calibration):
        raise InvalidValueError(
            f"{needed_by} needs a Calibration (or the path of a report or overlay); got a "
            f"{type(calibration).__name__}"
        )
    return calibration


# -- files -----------------------------------------------------------------------------------------
def load_calibration(path: str | os.PathLike) -> Calibration:
    """Read a calibration from the files ``modcal calibrate`` writes: the ``--report`` JSON (its
    ``calibrated_origins`` section) or the ``--overlay`` YAML (its ``kinematics`` section, each
    joint's x, y, z [m] and ``quaternion`` [qx, qy, qz, qw], or roll, pitch, yaw [rad] (URDF rpy)
    when it has no quaternion), and from either its ``compliance`` section when there is one.
    Errors name the file and the bad key or value."""
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidValueError(f"load_calibration needs a file path; got a {type(path).__name__}")
    path = Path(path)
    where = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModcalError(
            f"calibration file {where!r} does not exist (give the --report JSON or --overlay YAML "
            "that modcal calibrate wrote)"
        ) from None
    except UnicodeDecodeError:
        raise ModcalError(
            f"calibration file {where!r} is not a text file (give the --report JSON or --overlay "
            "YAML that modcal calibrate wrote)"
        ) from None
    except OSError as err:
        raise ModcalError(
            f"cannot read calibration file {where!r}: {err.strerror or err}"
        ) from None
    document = _parse(text, where, path.suffix.lower())
    if not isinstance(document, dict):
        raise ModcalError(
            f"{where}: neither a modcal calibrate --report JSON nor an --overlay YAML (it reads as "
            f"a {type(document).__name__}, not a mapping with 'calibrated_origins' or 'kinematics')"
        )
    compliance = (
        JointCompliances.from_mapping(document["compliance"], f"{where}: compliance")
        if isinstance(document, dict) and "compliance" in document
        else None
    )
    if "calibrated_origins" in document:
        origins = _report_origins(document["calibrated_origins"], where)
        robot, digest = document.get("model"), document.get("calibration_hash")
    elif "kinematics" in document:
        origins = _overlay_origins(document["kinematics"], where)
        robot, digest = document.get("robot"), document.get("hash")
    elif {"parameters", "calibration", "model"} <= set(document):
        raise ModcalError(
            f"{where}: this modcal calibrate report has no 'calibrated_origins' section (an older "
            "modcal_pin wrote it, or the calibration was first-order, which has no URDF origins); "
            "run modcal calibrate again with --report or --overlay"
        )
    else:
        raise ModcalError(
            f"{where}: neither a modcal calibrate --report JSON (key 'calibrated_origins') nor an "
            f"--overlay YAML (key 'kinematics'); its keys: {joint_hint(map(str, document))}"
        )
    for key, value in (("robot", robot), ("hash", digest)):
        if value is not None and not isinstance(value, str):
            raise InvalidValueError(
                f"{where}: the calibration's {key} must be a string; got {value!r}"
            )
    return Calibration(origins, robot, digest, compliance)


def _parse(text: str, where: str, suffix: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        if suffix == ".json":
            raise ModcalError(
                f"{where}: not valid JSON (line {err.lineno}, column {err.colno}: {err.msg})"
            ) from None
    try:
        return load_yaml(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(err, "problem", None) or type(err).__name__
        raise ModcalError(
            f"{where}: neither JSON nor YAML{at}: {problem}; give the --report JSON or --overlay "
            "YAML that modcal calibrate wrote"
        ) from None


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise InvalidValueError(f"{where} = {value!r}: not a number")
    try:
        number = float(value)
    except ValueError:
        raise InvalidValueError(f"{where} = {value!r}: not a number") from None
    if not math.isfinite(number):
        raise InvalidValueError(f"{where} = {value!r}: not a finite number")
    return number


def _vector(value, size: int, where: str) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise InvalidValueError(f"{where} = {value!r}: expected a list of {size} numbers")
    return np.array([_number(v, f"{where}[{i}]") for i, v in enumerate(value)])


def _rotation_of_quaternion(value, where: str) -> np.ndarray:
    q = _vector(value, 4, where)
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise InvalidValueError(
            f"{where} = {value!r}: not a unit quaternion (norm {norm:.6g}); give "
            "[qx, qy, qz, qw] with norm 1"
        )
    return quaternion_to_matrix(q)


def _entries(section, where: str, name: str) -> dict:
    if not isinstance(section, dict) or not section:
        raise InvalidValueError(
            f"{where}: '{name}' must map URDF joint names to origins; got {section!r}"[:300]
        )
    for joint, entry in section.items():
        if not isinstance(entry, dict):
            raise InvalidValueError(
                f"{where}: {name}.{joint} must be a mapping of origin values; got {entry!r}"[:300]
            )
    return section


def _report_origins(section, where: str) -> dict[str, np.ndarray]:
    out = {}
    for joint, entry in _entries(section, where, "calibrated_origins").items():
        key = f"{where}: calibrated_origins.{joint}"
        R_quaternion = (
            _rotation_of_quaternion(entry["quaternion"], f"{key}.quaternion")
            if "quaternion" in entry
            else None
        )
        if "matrix" in entry:
            matrix = entry["matrix"]
            if not (isinstance(matrix, list) and len(matrix) == 4):
                raise InvalidValueError(f"{key}.matrix: expected 4 rows of 4 numbers")
            T = np.array([_vector(row, 4, f"{key}.matrix[{i}]") for i, row in enumerate(matrix)])
            T = _check_origin(T, f"{key}.matrix").copy()
            if (
                R_quaternion is not None
                and np.abs(R_quaternion - T[:3, :3]).max() > AGREEMENT_TOLERANCE
            ):
                raise InvalidValueError(
                    f"{key}: its quaternion and matrix give different rotations; fix or drop one"
                )
            if (
                "xyz" in entry
                and np.abs(_vector(entry["xyz"], 3, f"{key}.xyz") - T[:3, 3]).max()
                > AGREEMENT_TOLERANCE
            ):
                raise InvalidValueError(
                    f"{key}: its xyz and matrix give different translations; fix or drop one"
                )
        else:
            missing = [k for k in ("xyz", "quaternion") if k not in entry]
            if missing:
                raise InvalidValueError(
                    f"{key} has no {' or '.join(repr(m) for m in missing)} (give 'matrix', or "
                    "'xyz' and 'quaternion')"
                )
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R_quaternion, _vector(entry["xyz"], 3, f"{key}.xyz")
        out[str(joint)] = T
    return out


def _overlay_origins(section, where: str) -> dict[str, np.ndarray]:
    out = {}
    for joint, entry in _entries(section, where, "kinematics").items():
        key = f"{where}: kinematics.{joint}"
        T = np.eye(4)
        needed: tuple[str, ...]
        if "quaternion" in entry:
            T[:3, :3] = _rotation_of_quaternion(entry["quaternion"], f"{key}.quaternion")
            needed = ("x", "y", "z")
        else:
            needed = ("x", "y", "z", "roll", "pitch", "yaw")
        missing = [k for k in needed if k not in entry]
        if missing:
            raise InvalidValueError(
                f"{key} has no {', '.join(repr(m) for m in missing)} (an overlay joint needs x, "
                "y, z and a quaternion [qx, qy, qz, qw] or roll, pitch, yaw)"
            )
        values = {k: _number(entry[k], f"{key}.{k}") for k in needed}
        if "quaternion" not in entry:
            T[:3, :3] = rpy_to_matrix(np.array([values["roll"], values["pitch"], values["yaw"]]))
        T[:3, 3] = values["x"], values["y"], values["z"]
        out[str(joint)] = T
    return out
