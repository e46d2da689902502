"""Calibrate three real robots from their motion-capture recordings (examples/data/README.md).

Each protocol prints one JSON line: the error model's size, what was identifiable, the RMS errors
on the calibration rows and on held-out rows, before (the nominal robot, registered) and after,
the largest joint-origin change, the noise estimated from the residuals, and the identification
time. Every protocol runs on the defaults: no noise level is given, so each set's noise is
estimated from its own residuals, and the default tolerances are the prior. The device frame
and the markers are estimated and kept out of the robot; held-out rows are seen through the
registration fitted on the calibration rows.

    python examples/real_data.py                 # all protocols on their published split, about 5 s
    python examples/real_data.py tiago           # one of: tiago, tiago_4_markers, talos, tiago_pro
    python examples/real_data.py --splits 10 talos tiago_pro   # mean, std, min, max over split seeds 0-9
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from modcal_pin import (
    CsvOptions,
    IdentifyOptions,
    Problem,
    error_layout,
    evaluate,
    identify,
    load_model,
    read_csv,
)
from modcal_pin.output.origin_changes import origin_changes
from modcal_pin.planning.prediction import predicted_position_std

DATA = Path(__file__).parent / "data"
TIAGO_FIT = DATA / "tiago" / "qualisys_2021-11-30_static_postures.csv"
TIAGO_VALIDATE = DATA / "tiago" / "qualisys_2021-11-26_static_postures.csv"


def _figures(stats) -> dict:
    out = {"rms_position_mm": round(stats.rms_position_m * 1e3, 4)}
    if stats.rms_orientation_rad is not None:
        out["rms_orientation_mrad"] = round(stats.rms_orientation_rad * 1e3, 4)
    return out


def largest_origin_change(result) -> tuple[float, float]:
    """The largest change of any calibrated joint origin from nominal: (metres, radians)."""
    changes = origin_changes(result)
    return max(c.translation_m for c in changes), max(c.rotation_rad for c in changes)


def predicted_held_out_mm(model, result, held_out) -> float:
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


def run(name, model, fit, held_out, options=None, per_marker=False) -> dict:
    """Calibrate ``model`` on ``fit`` and score it on ``held_out``; the protocol's JSON line as a dict."""
    layout = error_layout(model, tool=False)  # the markers are estimated: no tool block
    result = identify(Problem(model, fit, layout), options or IdentifyOptions())
    move_m, move_rad = largest_origin_change(result)
    line = {
        "protocol": name,
        "rows": {"calibration": len(fit), "held_out": len(held_out)},
        "n_parameters": result.statistics.full_layout.size,
        "n_identifiable": result.statistics.n_identifiable,
        "calibration": {
            "before": _figures(result.statistics.before),
            "after": _figures(result.statistics.after),
        },
        "held_out": {
            "before": _figures(evaluate(model, held_out, registration=result.registration.before)),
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
    if per_marker:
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


def tiago(markers=("1",)) -> dict:
    model = load_model(str(DATA / "tiago" / "tiago_48_schunk.urdf"), ["wrist_ft_tool_link"])
    fit = read_csv(
        TIAGO_FIT, CsvOptions(prismatic_joints=["torso_lift_joint"], markers=list(markers))
    )
    held_out = read_csv(
        TIAGO_VALIDATE, CsvOptions(prismatic_joints=["torso_lift_joint"], markers=list(markers))
    )
    name = "tiago" if len(markers) == 1 else f"tiago_{len(markers)}_markers"
    return run(name, model, fit, held_out, per_marker=len(markers) > 1)


def split(data, n_held_out: int, seed: int = 0):
    order = np.random.default_rng(seed).permutation(len(data))
    return data.subset(np.sort(order[n_held_out:])), data.subset(np.sort(order[:n_held_out]))


def talos(seed: int = 0) -> dict:
    model = load_model(str(DATA / "talos" / "talos_full_v2.urdf"), ["gripper_left_base_link"])
    fit, held_out = split(read_csv(DATA / "talos" / "talos_left_arm_02_10_contact.csv"), 20, seed)
    return run("talos", model, fit, held_out)


def tiago_pro(seed: int = 0) -> dict:
    model = load_model(
        str(DATA / "tiago_pro" / "tiago_pro_right_arm_kinematics.urdf"),
        ["gripper_right_pal_atc_base_link"],
    )
    data = read_csv(
        DATA / "tiago_pro" / "calibration_samples_20260805_1246.csv",
        CsvOptions(prismatic_joints=["torso_lift_joint"]),
    )
    fit, held_out = split(data, 12, seed)
    return run("tiago_pro", model, fit, held_out)


PROTOCOLS = {
    "tiago": tiago,
    "tiago_4_markers": lambda: tiago(("1", "2", "3", "4")),
    "talos": talos,
    "tiago_pro": tiago_pro,
}
SPLIT_PROTOCOLS = {
    "talos": talos,
    "tiago_pro": tiago_pro,
}  # one recording, held-out rows drawn by a seed


def _spread(values) -> dict:
    a = np.array(values, dtype=float)
    return {
        "mean": round(float(a.mean()), 4),
        "std": round(float(a.std()), 4),
        "min": round(float(a.min()), 4),
        "max": round(float(a.max()), 4),
    }


def over_splits(name: str, n: int) -> dict:
    """The protocol on split seeds 0..n-1: held-out figures and largest origin change, spread."""
    lines = [SPLIT_PROTOCOLS[name](seed) for seed in range(n)]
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
    return out


def main(argv) -> int:
    splits = 0
    if argv[:1] == ["--splits"]:
        if len(argv) < 2 or not argv[1].isdigit() or int(argv[1]) < 1:
            print("--splits takes a whole number >= 1", file=sys.stderr)
            return 2
        splits, argv = int(argv[1]), argv[2:]
    known = SPLIT_PROTOCOLS if splits else PROTOCOLS
    for name in argv or known:
        if name not in known:
            print(f"unknown protocol {name!r}; known: {', '.join(known)}", file=sys.stderr)
            return 2
        print(json.dumps(over_splits(name, splits) if splits else known[name]()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
