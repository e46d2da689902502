"""The ROS outputs on the command line: ``calibrate --ur-kinematics / --xacro-overlay /
--keep-structure`` and ``modcal export``; notes about what a UR kinematics file cannot hold go to
stderr."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING

import yaml

from ..engine.error_model import ErrorLayout
from ..engine.identify import Problem, evaluate, identify
from ..exceptions import ModcalError
from ..files import refuse_overwriting_inputs, write_all_atomic
from ..output.calibration import (
    Calibration,
    calibration_between,
    calibration_of,
    load_calibration,
)
from ..output.export import calibration_hash
from ..robot.model import KinematicModel
from ..ros.ik_structure import axis_relations, structure_summary
from ..ros.keep_structure import keep_structure
from ..ros.ur_kinematics import (
    disagreement,
    offset_lines,
    read_ur_kinematics,
    ur_arm,
    ur_kinematics,
    ur_kinematics_yaml,
)
from ..ros.xacro_overlay import read_xacro_overlay, xacro_overlay_yaml
from ..yaml_files import load_yaml
from .inputs import input_files, load_robot

if TYPE_CHECKING:
    from ..engine.contact_fit import ContactResult
    from ..engine.diagnostics import ErrorStats
    from ..engine.registration import Registration
    from ..engine.result import CalibrationResult, RobotFit
    from ..measurements.measurement_set import MeasurementSet

HASH_CARRIED = (
    "hash carried from {file} (the controller's calibration checksum): ur_robot_driver's check "
    "passes, but the values above are modcal's, not the controller's own"
)
HASH_OWN = (
    "hash: modcal's calibration hash, not a controller checksum: ur_robot_driver will log that the "
    "robot's calibration does not match this file; TF and planning use these "
    "values, the controller keeps its own"
)


@dataclass(frozen=True)
class RosOutputs:
    """What the ROS flags of one command ask for, checked against the robot before any work."""

    ur_path: str | None
    overlay_path: str | None
    factory_hash: str | None
    factory_file: str | None

    def texts(
        self,
        model: KinematicModel,
        calibration: Calibration,
        fit: RobotFit | None = None,
    ) -> tuple[list, dict]:
        """[(path, text)] to write and the report's ``ur_kinematics`` section (empty without
        one); ``fit``: the calibration's robot fit, whose std the offsets carry."""
        out, section = [], {}
        if self.overlay_path:
            out.append((self.overlay_path, xacro_overlay_yaml(model, calibration)))
        if self.ur_path:
            kinematics = ur_kinematics(model, calibration)
            digest = self.factory_hash or calibration.hash or calibration_hash(kinematics.origins())
            lines = offset_lines(kinematics)
            what = (
                f"calibrated by modcal_pin ({calibration.hash})"
                if calibration.origins
                else "nominal"
            )
            comments = [
                f"UR kinematics (ur_description kinematics_params) of {model.name}, {what}; m, rad",
                HASH_CARRIED.format(file=self.factory_file) if self.factory_hash else HASH_OWN,
                *lines,
            ]
            out.append((self.ur_path, ur_kinematics_yaml(kinematics, digest, comments)))
            offsets = [_with_std(o.as_dict(), fit) for o in kinematics.offsets]
            section = {
                "file": self.ur_path,
                "hash": digest,
                "hash_from": self.factory_file or "modcal",
                "tcp_offset": [o for o in offsets if o["where"] == "tool"],
                "base_offset": [o for o in offsets if o["where"] == "base"],
                "other_offset": [o for o in offsets if o["where"] == "other"],
            }
            for line in lines:
                print(f"modcal: warning: {line}", file=sys.stderr)
        return out, section


def _with_std(entry: dict, fit: RobotFit | None) -> dict:
    """An offset entry with the std [m, rad] of its block's parameters when a calibration found
    it."""
    if fit is not None and f"{entry['joint']}.dx" in fit.layout.names:
        k = fit.layout.index(f"{entry['joint']}.dx")
        entry["std"] = [float(v) for v in fit.std[k : k + 6]]
        entry["identifiable"] = [bool(v) for v in fit.identifiable[k : k + 6]]
    return entry


def ros_outputs(
    args: argparse.Namespace, model: KinematicModel, ur_path: str | None, overlay_path: str | None
) -> RosOutputs:
    """The ROS outputs asked for, the robot checked as a UR arm and ``--ur-kinematics-in`` read
    first."""
    factory = getattr(args, "ur_kinematics_in", None)
    if factory and not ur_path:
        raise ModcalError(
            "--ur-kinematics-in is the robot's factory kinematics "
            "file: it needs --ur-kinematics OUT"
        )
    arm = ur_arm(model) if ur_path else None
    digest = None
    if arm is not None and factory:
        origins, digest = read_ur_kinematics(factory)
        metres, radians = disagreement(arm, origins)
        if max(metres, radians) > 1e-6:
            print(
                f"modcal: warning: {model.source}'s six joint origins are not those of {factory} "
                f"(up to {metres * 1e3:.4g} mm, {radians * 1e3:.4g} mrad apart): the URDF was made "
                "from another kinematics file; the calibrated values are absolute and are "
                f"written anyway, with {factory}'s hash",
                file=sys.stderr,
            )
    return RosOutputs(ur_path, overlay_path, digest, factory)


def read_any_calibration(path: str | os.PathLike) -> Calibration:
    """A calibration from a ``calibrate --report`` JSON, an ``--overlay`` YAML or a xacro
    overlay."""
    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read()
        document = json.loads(text) if str(path).lower().endswith(".json") else load_yaml(text)
    except (OSError, ValueError, yaml.YAMLError, ModcalError):  # load_calibration says why, by name
        document = None
    if isinstance(document, dict) and "calibrated" in document and "joints" in document:
        return read_xacro_overlay(path)
    return load_calibration(path)


def run_export(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs(
        [args.output], input_files(args, "robot", "calibration", "ur_kinematics_in")
    )
    model = load_robot(args)
    calibration = (
        read_any_calibration(args.calibration) if args.calibration else Calibration({}, model.name)
    )
    if args.format == "ur-kinematics":
        outputs = ros_outputs(args, model, args.output, None)
    else:
        outputs = ros_outputs(args, model, None, args.output)
    texts, _ = outputs.texts(model, calibration)
    write_all_atomic(texts)
    what = (
        f"calibration {calibration.hash} ({len(calibration.origins)} joint origins)"
        if args.calibration
        else "the nominal robot (no calibration given)"
    )
    print(f"{model.name}: {args.format} of {what}")
    print(f"wrote {args.output}")
    return 0


def _registered(
    result: CalibrationResult, calibrated: KinematicModel, data: MeasurementSet, measure: str
) -> tuple[Registration, ErrorStats]:
    """The registration of ``calibrated`` to ``data`` (``result``'s when both ends are known, else
    refitted with ``result``'s options) and the calibration statistics through it."""
    if result.registration.known_base and result.registration.known_marker:
        fitted = result.registration.fitted
        return fitted, evaluate(calibrated, data, measure, fitted)
    refit = identify(
        Problem(
            calibrated,
            data,
            ErrorLayout(()),
            measure=measure,
            known_base=result.registration.known_base,
            known_marker=result.registration.known_marker,
        ),
        result.options,
    )
    return refit.registration.fitted, refit.statistics.after


def keep_structure_result(
    args: argparse.Namespace,
    result: CalibrationResult,
    data: MeasurementSet,
    held_out: MeasurementSet | None,
    measure: str,
) -> tuple[CalibrationResult, dict]:
    """With ``--keep-structure``: the result with the nominal axis relations held (its calibrated
    robot, registration refitted, ``after``) and the report's ``keep_structure`` section."""
    if not getattr(args, "keep_structure", False):
        return result, {}
    kept = keep_structure(result)
    data = result.fit.bent(data)  # a compliant calibration predicts from the bent joints
    held_out = None if held_out is None else result.fit.bent(held_out)
    registration, after = _registered(result, kept.calibrated, data, measure)
    section = {
        "relations": kept.relations,
        "chi_square": kept.chi_square,
        "steps": kept.steps,
        "largest_change": kept.largest_change,
        "calibration": {"free": result.statistics.after.as_dict(), "kept": after.as_dict()},
    }
    line = (
        f"kept {kept.relations} nominal axis relations (chi-square {kept.chi_square:.4g}): "
        f"calibration RMS position error {result.statistics.after.rms_position_m * 1e3:.4f} mm "
        f"(free) -> {after.rms_position_m * 1e3:.4f} mm"
    )
    if held_out is not None:
        free, ours = (
            evaluate(m, held_out, measure, r)
            for m, r in (
                (result.fit.calibrated, result.registration.fitted),
                (kept.calibrated, registration),
            )
        )
        section["validation"] = {"free": free.as_dict(), "kept": ours.as_dict()}
        line += (
            f"; validation {free.rms_position_m * 1e3:.4f} -> {ours.rms_position_m * 1e3:.4f} mm"
        )
    print(line)
    kept_result = dataclasses.replace(
        result,
        fit=dataclasses.replace(result.fit, calibrated=kept.calibrated),
        registration=dataclasses.replace(result.registration, fitted=registration),
        statistics=dataclasses.replace(result.statistics, after=after),
    )
    return kept_result, {"keep_structure": section}


def calibrate_texts(
    outputs: RosOutputs, model: KinematicModel, result: CalibrationResult
) -> tuple[list, dict]:
    """The ROS files of a calibration and the report's ``ur_kinematics`` and ``ik_structure``
    sections; with ROS outputs, a warning on stderr when the axis relations analytic IK relies on
    are broken."""
    relations = (
        axis_relations(model, result.fit.calibrated, result) if result.fit.calibrated.rigid else []
    )
    return _ros_texts(outputs, model, relations, calibration_of(result), result.fit)


def contact_texts(
    outputs: RosOutputs, model: KinematicModel, result: ContactResult
) -> tuple[list, dict]:
    """:func:`calibrate_texts` of a contact calibration: the same files from its calibrated and
    nominal robots, the axis relations with their std from its covariance."""
    fit = result.fit
    relations = axis_relations(model, fit.calibrated, result) if fit.calibrated.rigid else []
    calibration = calibration_between(fit.nominal, fit.calibrated, fit.layout)
    return _ros_texts(outputs, model, relations, calibration, fit)


def _ros_texts(
    outputs: RosOutputs,
    model: KinematicModel,
    relations: list,
    calibration: Calibration,
    fit: RobotFit,
) -> tuple[list, dict]:
    extra: dict = {"ik_structure": [r.as_dict() for r in relations]}
    if not (outputs.ur_path or outputs.overlay_path):
        return [], extra
    summary = structure_summary(relations)
    if summary:
        print(f"modcal: warning: {summary}", file=sys.stderr)
    texts, section = outputs.texts(model, calibration, fit)
    return texts, ({"ur_kinematics": section, **extra} if section else extra)
