"""Calibrate three real robots from their motion-capture recordings (examples/data/README.md).

Each protocol prints one JSON line: the error model's size, what was identifiable, the RMS errors
on the calibration rows and on held-out rows, before (the nominal robot, registered) and after,
the largest joint-origin change, the noise estimated from the residuals, and the identification
time. Every protocol runs on the defaults: no noise level is given, so each set's noise is
estimated from its own residuals, and the default tolerances are the prior. The device frame
and the markers are estimated and kept out of the robot; held-out rows are seen through the
registration fitted on the calibration rows.

``--compliance all`` (or ``--compliance JOINT,JOINT,...``) adds joint compliances
(:mod:`modcal_pin.engine.compliance`) on the gravity torques of the URDF's inertias: each
protocol then prints its geometric-only line and then the compliant line, which lists each
compliance [rad/(N m), m/N for a prismatic joint] with its std and whether the data identify it,
and scores the held-out rows at the joint values the compliances bend them to. A robot whose URDF
has no inertias (TIAGo Pro's) gets a one-line error on stderr naming the links, and the script
exits 1 after the other protocols.

    python examples/real_data.py                 # all protocols on their published split, about 5 s
    python examples/real_data.py tiago           # one of: tiago, tiago_4_markers, talos, tiago_pro
    python examples/real_data.py --splits 10 talos tiago_pro   # mean, std, min, max over split
    seeds 0-9 (tiago: both days pooled, 62 of the 99 postures held out, as published)
    python examples/real_data.py --compliance all tiago_4_markers
    python examples/real_data.py --compliance all --splits 10 talos tiago
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modcal_pin import (
    CalibrationResult,
    CsvOptions,
    ErrorLayout,
    IdentifyOptions,
    KinematicModel,
    MeasurementSet,
    ModcalError,
    Problem,
    compliance_blocks,
    error_layout,
    evaluate,
    identify,
    load_model,
    read_csv,
)
from modcal_pin.engine.diagnostics import ErrorStats
from modcal_pin.output.origin_changes import origin_changes
from modcal_pin.planning.prediction import predicted_position_std
from modcal_pin.robot.gravity import compliant_joints

DATA = Path(__file__).parent / "data"
TIAGO_FIT = DATA / "tiago" / "qualisys_2021-11-30_static_postures.csv"
TIAGO_VALIDATE = DATA / "tiago" / "qualisys_2021-11-26_static_postures.csv"


def _figures(stats: ErrorStats) -> dict:
    out = {"rms_position_mm": round(stats.rms_position_m * 1e3, 4)}
    if stats.rms_orientation_rad is not None:
        out["rms_orientation_mrad"] = round(stats.rms_orientation_rad * 1e3, 4)
    return out


def largest_origin_change(result: CalibrationResult) -> tuple[float, float]:
    """The largest change of any calibrated joint origin from nominal: (metres, radians)."""
    changes = origin_changes(result)
    return max(c.translation_m for c in changes), max(c.rotation_rad for c in changes)


def predicted_held_out_mm(
    model: KinematicModel, result: CalibrationResult, held_out: MeasurementSet
) -> float:
    """The held-out RMS position error the fit predicts for its first measured point: the model's
    std at the held-out configurations and the estimated noise (three axes), combined."""
    key = result.statistics.point_keys[0]
    marker = key.split(":", 1)[1] if ":" in key else None
    values = held_out.values_for(model.joints, model.joint_kinds)
    std2 = np.mean(
        np.sum(predicted_position_std(result, values, model.frames[0], marker) ** 2, axis=1)
    )
    noise = next(iter(result.statistics.noise["estimated"].values()))
    return round(float(np.sqrt(std2 + 3 * noise**2)) * 1e3, 4)


@dataclass(frozen=True)
class Case:
    """A protocol's data: the nominal ``model``, the calibration and held-out rows, and whether
    the held-out figures are also given per marker."""

    name: str
    model: KinematicModel
    fit: MeasurementSet
    held_out: MeasurementSet
    per_marker: bool = False


def _layout(model: KinematicModel, compliance: str | None) -> ErrorLayout:
    """The robot's blocks (no tool block: the markers are estimated), with the compliance blocks
    of ``compliance`` ("all" or JOINT,JOINT,...; None: none)."""
    layout = error_layout(model, tool=False)
    if compliance is None:
        return layout
    joints = model.joints if compliance == "all" else compliance.split(",")
    return compliance_blocks(layout, compliant_joints(model, joints))


def _compliances(result: CalibrationResult) -> dict:
    """Each compliance block: its value [rad/(N m) or m/N], std and whether it is identified."""
    fit, out = result.fit, {}
    for i in np.flatnonzero(fit.layout.is_compliance):
        out[fit.layout.names[i].rsplit(".", 1)[0]] = {
            "c": float(fit.parameters.values[i]),
            "std": float(f"{fit.std[i]:.3g}"),
            "identifiable": bool(fit.identifiable[i]),
        }
    return out


def run(case: Case, compliance: str | None = None, options: IdentifyOptions | None = None) -> dict:
    """Calibrate ``case.model`` on ``case.fit`` (with the compliances of ``compliance``) and score
    it on ``case.held_out``; the protocol's JSON line as a dict."""
    model, fit = case.model, case.fit
    result = identify(Problem(model, fit, _layout(model, compliance)), options or IdentifyOptions())
    held_out = result.fit.bent(case.held_out)  # itself without compliances
    move_m, move_rad = largest_origin_change(result)
    line = {
        "protocol": case.name,
        "rows": {"calibration": len(fit), "held_out": len(held_out)},
        "n_parameters": result.statistics.full_layout.size,
        "n_identifiable": result.statistics.n_identifiable,
        "calibration": {
            "before": _figures(result.statistics.before),
            "after": _figures(result.statistics.after),
        },
        "held_out": {
            "before": _figures(
                evaluate(model, case.held_out, registration=result.registration.before)
            ),
            "after": _figures(
                evaluate(result.fit.calibrated, held_out, registration=result.registration.fitted)
            ),
        },
        "held_out_predicted_mm": predicted_held_out_mm(model, result, held_out),
        "largest_origin_change": {"mm": round(move_m * 1e3, 3), "mrad": round(move_rad * 1e3, 3)},
        "noise_estimated": {
            k: round(v * 1e3, 4) for k, v in result.statistics.noise["estimated"].items()
        },
        "outliers": [o.row for o in result.statistics.outliers],
        "time_s": round(result.convergence.time_s, 4),
    }
    if compliance is not None:
        line["compliance"] = _compliances(result)
    if case.per_marker:
        keys, index = held_out.point_keys(model.frames)
        line["held_out_per_marker"] = {
            key: _figures(
                evaluate(
                    result.fit.calibrated,
                    held_out.subset(np.flatnonzero(index == k)),
                    registration=result.registration.fitted,
                )
            )
            for k, key in enumerate(keys)
        }
    return line


def _tiago_model() -> KinematicModel:
    return load_model(str(DATA / "tiago" / "tiago_48_schunk.urdf"), ["wrist_ft_tool_link"])


def _tiago_days(markers: Sequence[str]) -> tuple[MeasurementSet, MeasurementSet]:
    options = CsvOptions(prismatic_joints=["torso_lift_joint"], markers=list(markers))
    return read_csv(TIAGO_FIT, options), read_csv(TIAGO_VALIDATE, options)


def tiago(markers: Sequence[str] = ("1",)) -> Case:
    """TIAGo as published: calibrate on 2021-11-30, hold out 2021-11-26."""
    fit, held_out = _tiago_days(markers)
    name = "tiago" if len(markers) == 1 else f"tiago_{len(markers)}_markers"
    return Case(name, _tiago_model(), fit, held_out, per_marker=len(markers) > 1)


def pooled(a: MeasurementSet, b: MeasurementSet, joints: Sequence[str]) -> MeasurementSet:
    """The rows of ``a`` then those of ``b``, with the columns of ``joints`` only (the days' files
    have different extra columns)."""
    sigma = None
    if a.position_sigma is not None and b.position_sigma is not None:
        sigma = np.vstack([a.position_sigma, b.position_sigma])
    return MeasurementSet(
        tuple(joints),
        np.vstack([a.values_for(joints), b.values_for(joints)]),
        np.vstack([a.positions, b.positions]),
        None if a.rotations is None else np.vstack([a.rotations, b.rotations]),
        a.frames + b.frames,
        a.markers + b.markers,
        sigma,
    )


def tiago_split(seed: int = 0) -> Case:
    """TIAGo's two days pooled (the base rigid body is defined the same on both), 62 of the 99
    postures held out as in the published split."""
    model, (first, second) = _tiago_model(), _tiago_days(("1",))
    fit, held_out = split(pooled(first, second, model.joints), len(second), seed)
    return Case("tiago", model, fit, held_out)


def split(
    data: MeasurementSet, n_held_out: int, seed: int = 0
) -> tuple[MeasurementSet, MeasurementSet]:
    order = np.random.default_rng(seed).permutation(len(data))
    return data.subset(np.sort(order[n_held_out:])), data.subset(np.sort(order[:n_held_out]))


def talos(seed: int = 0) -> Case:
    model = load_model(str(DATA / "talos" / "talos_full_v2.urdf"), ["gripper_left_base_link"])
    fit, held_out = split(read_csv(DATA / "talos" / "talos_left_arm_02_10_contact.csv"), 20, seed)
    return Case("talos", model, fit, held_out)


def tiago_pro(seed: int = 0) -> Case:
    model = load_model(
        str(DATA / "tiago_pro" / "tiago_pro_right_arm_kinematics.urdf"),
        ["gripper_right_pal_atc_base_link"],
    )
    data = read_csv(
        DATA / "tiago_pro" / "calibration_samples_20260805_1246.csv",
        CsvOptions(prismatic_joints=["torso_lift_joint"]),
    )
    fit, held_out = split(data, 12, seed)
    return Case("tiago_pro", model, fit, held_out)


CASES = {
    "tiago": tiago,
    "tiago_4_markers": lambda: tiago(("1", "2", "3", "4")),
    "talos": talos,
    "tiago_pro": tiago_pro,
}
SPLIT_CASES = {
    "tiago": tiago_split,
    "talos": talos,
    "tiago_pro": tiago_pro,
}  # held-out rows drawn by a seed


def _geometric_line(case: Callable[[], Case]) -> Callable[[], dict]:
    return lambda: run(case())


PROTOCOLS = {name: _geometric_line(case) for name, case in CASES.items()}  # JSON lines


def _spread(values: Sequence[float]) -> dict:
    a = np.array(values, dtype=float)
    return {
        "mean": round(float(a.mean()), 4),
        "std": round(float(a.std()), 4),
        "min": round(float(a.min()), 4),
        "max": round(float(a.max()), 4),
    }


def over_splits(name: str, n: int, compliance: str | None = None) -> dict:
    """The protocol on split seeds 0..n-1: held-out figures and largest origin change, spread."""
    lines = [run(SPLIT_CASES[name](seed), compliance) for seed in range(n)]
    out = {
        "protocol": name,
        "splits": n,
        "held_out_rms_position_mm": _spread(
            [x["held_out"]["after"]["rms_position_mm"] for x in lines]
        ),
        "held_out_predicted_mm": _spread([x["held_out_predicted_mm"] for x in lines]),
        "largest_origin_change_mm": _spread([x["largest_origin_change"]["mm"] for x in lines]),
    }
    if "rms_orientation_mrad" in lines[0]["held_out"]["after"]:
        out["held_out_rms_orientation_mrad"] = _spread(
            [x["held_out"]["after"]["rms_orientation_mrad"] for x in lines]
        )
    if compliance is not None:
        out["compliance"] = compliance
        out["compliances_identified"] = _spread(
            [sum(c["identifiable"] for c in x["compliance"].values()) for x in lines]
        )
    return out


def _lines(name: str, splits: int, compliance: str | None) -> Iterator[dict]:
    """The protocol's JSON lines: geometric only, then (with ``compliance``) compliant."""
    variants = (None,) if compliance is None else (None, compliance)
    case = None if splits else CASES[name]()
    for variant in variants:
        yield over_splits(name, splits, variant) if splits else run(case, variant)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("protocols", nargs="*", help="protocols to run (default: all)")
    parser.add_argument("--splits", type=int, default=0, help="split seeds 0..N-1")
    parser.add_argument(
        "--compliance",
        metavar="JOINTS",
        help="joint compliances on 'all' chain joints or on JOINT,JOINT,...",
    )
    args = parser.parse_args(argv)
    if args.splits < 0:
        parser.error("--splits takes a whole number >= 1")
    known = SPLIT_CASES if args.splits else CASES
    unknown = [name for name in args.protocols if name not in known]
    if unknown:
        parser.error(f"unknown protocol(s) {unknown}; known: {', '.join(known)}")
    status = 0
    for name in args.protocols or known:
        try:
            for line in _lines(name, args.splits, args.compliance):
                print(json.dumps(line), flush=True)
        except ModcalError as err:
            print(f"{name}: {err}", file=sys.stderr, flush=True)
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
