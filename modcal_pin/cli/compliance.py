"""What the joint-compliance flags mean (their grammar: :mod:`.arguments`): which joints bend
(``--compliance``), the payload (``--payload-kg``, ``--payload-com``) and, for ``simulate`` and
``evaluate``, true or calibrated compliances in a file (``--compliance-std``,
``--compliance-file``, ``--compliance-out``)."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..engine.compliance import JointCompliances
from ..engine.error_model import ErrorLayout, compliance_blocks
from ..exceptions import InvalidValueError, ModcalError
from ..robot.gravity import Payload, compliant_joints
from ..robot.model import KinematicModel


def payload_of(args: argparse.Namespace) -> Payload | None:
    """The payload of the command line (None when neither flag is given)."""
    mass, com = getattr(args, "payload_kg", None), getattr(args, "payload_com", None)
    if mass is None and com is None:
        return None
    if mass is not None and not (np.isfinite(mass) and mass >= 0):
        raise ModcalError(f"--payload-kg {mass:g}: a payload mass must be 0 kg or more")
    try:
        xyz = tuple(float(v) for v in com.split(",")) if com else (0.0, 0.0, 0.0)
    except ValueError:
        xyz = ()
    if len(xyz) != 3 or not np.all(np.isfinite(xyz)):
        raise ModcalError(f"--payload-com {com!r}: give three numbers X,Y,Z [m]")
    return Payload(mass or 0.0, xyz)


def fitted_payload(args: argparse.Namespace) -> Payload | None:
    """The payload to bend the joints with when scoring a calibration: the flags', else the one
    the ``--registration`` report was fitted with (None: neither)."""
    given = payload_of(args)
    if given is not None or not getattr(args, "registration", None):
        return given
    try:
        with open(args.registration, encoding="utf-8") as handle:
            entry = json.load(handle).get("compliance", {}).get("payload")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(entry, dict):
        return None
    try:
        return Payload(entry["mass_kg"], tuple(entry["com_m"]))
    except (KeyError, TypeError, ValueError, InvalidValueError):
        raise ModcalError(
            f"{args.registration}: its compliance.payload {entry!r} is not {{mass_kg, com_m}}"
        ) from None


def compliant_layout(
    args: argparse.Namespace, model: KinematicModel, layout: ErrorLayout
) -> ErrorLayout:
    """``layout`` with the compliance blocks of ``--compliance`` (itself without)."""
    if not args.compliance:
        if getattr(args, "payload_kg", None) is not None:
            raise ModcalError(
                "--payload-kg loads the joints of --compliance; give --compliance too"
            )
        return layout
    return compliance_blocks(layout, _joints(model, args.compliance))


def _joints(model: KinematicModel, text: str) -> tuple[str, ...]:
    """The joints of ``--compliance``: movable chain joints (a fixed or unknown one named)."""
    names = model.joints if text == "all" else [n.strip() for n in text.split(",") if n.strip()]
    fixed = [n for n in names if n not in model.joints and n in model.structure.frame_names]
    if fixed:
        raise ModcalError(
            f"--compliance {text!r}: {fixed} not a movable joint on the measured chain (a fixed "
            f"joint cannot bend); movable joints: {', '.join(model.joints)}"
        )
    return compliant_joints(model, names)


def true_compliances(
    args: argparse.Namespace, model: KinematicModel, rng: np.random.Generator
) -> JointCompliances | None:
    """The truth's compliances of ``simulate``: read (``--compliance-file``), drawn
    (``--compliance`` with ``--compliance-std``), or None."""
    if args.compliance_file:
        if args.compliance or args.compliance_std is not None:
            raise ModcalError("--compliance-file gives the compliances: drop --compliance(-std)")
        return read_compliances(args.compliance_file)
    if args.compliance_std is None and not args.compliance:
        return None
    if not args.compliance or args.compliance_std is None:
        raise ModcalError(
            "simulated compliance needs both --compliance JOINTS and --compliance-std C"
        )
    if not (np.isfinite(args.compliance_std) and args.compliance_std > 0):
        raise ModcalError(f"--compliance-std {args.compliance_std:g}: it must be > 0 rad/(N m)")
    joints = _joints(model, args.compliance)
    values = np.abs(rng.normal(0.0, args.compliance_std, len(joints)))
    return JointCompliances(dict(zip(joints, map(float, values))), model.frames[0])


def read_compliances(path: str) -> JointCompliances:
    """A compliance file: YAML or JSON ``{payload_frame: FRAME, joints: {JOINT: c}}``, or a
    ``calibrate --report`` (its ``compliance`` section)."""
    from ..yaml_files import load_yaml

    try:
        with open(path, encoding="utf-8") as handle:
            document = load_yaml(handle.read())
    except OSError as err:
        raise ModcalError(f"cannot read compliance file {path!r}: {err.strerror or err}") from None
    except Exception as err:  # a YAML syntax error: its own message, on one line
        raise ModcalError(f"{path}: not valid YAML or JSON ({type(err).__name__})") from None
    if isinstance(document, dict) and "compliance" in document:
        document = document["compliance"]
    try:
        return JointCompliances.from_mapping(document, path)
    except InvalidValueError as err:
        raise ModcalError(str(err)) from None


def compliance_text(compliances: JointCompliances) -> str:
    """The compliance file of :func:`read_compliances` (JSON, which YAML reads too)."""
    return json.dumps(compliances.as_dict(), indent=2) + "\n"
