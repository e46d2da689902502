"""Calibrate three real robots from their motion-capture recordings (examples/data/README.md).

Each protocol prints one JSON line: the error model's size, what was identifiable, the RMS errors
on the calibration rows and on held-out rows, before (the nominal robot, registered) and after,
and the identification time. The device frame and the markers are estimated and kept out of the
robot; held-out rows are seen through the registration fitted on the calibration rows.

    python examples/real_data.py            # all protocols, about 10 s
    python examples/real_data.py tiago      # one of: tiago, tiago_4_markers, talos, tiago_pro
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from modcal_pin import IdentifyOptions, error_layout, evaluate, identify, load_model, read_csv
from modcal_pin.export import calibrated_origins
from modcal_pin.spatial import rotation_angle

DATA = Path(__file__).parent / "data"
TIAGO_FIT = DATA / "tiago" / "qualisys_2021-11-30_static_postures.csv"
TIAGO_VALIDATE = DATA / "tiago" / "qualisys_2021-11-26_static_postures.csv"


def _figures(stats) -> dict:
    out = {"rms_position_mm": round(stats.rms_position_m * 1e3, 4)}
    if stats.rms_orientation_rad is not None:
        out["rms_orientation_mrad"] = round(stats.rms_orientation_rad * 1e3, 4)
    return out


def largest_origin_change(model, result) -> tuple[float, float]:
    """The largest change of any calibrated joint origin from nominal: (metres, radians)."""
    new = calibrated_origins(model, result.calibrated, result.layout)
    old = calibrated_origins(model, model, result.layout)
    moves = [(np.linalg.norm(new[j][:3, 3] - old[j][:3, 3]), float(rotation_angle(old[j][:3, :3].T @ new[j][:3, :3])))
             for j in new]
    return max(m for m, _ in moves), max(a for _, a in moves)


def run(name, model, fit, held_out, options, per_marker=False) -> dict:
    """Calibrate ``model`` on ``fit`` and score it on ``held_out``; the protocol's JSON line as a dict."""
    layout = error_layout(model, tool=False)   # the markers are estimated: no tool block
    result = identify(model, fit, layout, options)
    move_m, move_rad = largest_origin_change(model, result)
    line = {
        "protocol": name,
        "rows": {"calibration": len(fit), "held_out": len(held_out)},
        "n_parameters": result.full_layout.size,
        "n_identifiable": result.n_identifiable,
        "calibration": {"before": _figures(result.before), "after": _figures(result.after)},
        "held_out": {"before": _figures(evaluate(model, held_out, registration=result.registration_before)),
                     "after": _figures(evaluate(result.calibrated, held_out, registration=result.registration))},
        "largest_origin_change": {"mm": round(move_m * 1e3, 3), "mrad": round(move_rad * 1e3, 3)},
        "outliers": [o.row for o in result.outliers],
        "time_s": round(result.time_s, 4),
    }
    if per_marker:
        keys, index = held_out.point_keys(model.frames)
        line["held_out_per_marker"] = {
            key: _figures(evaluate(result.calibrated, held_out.subset(np.flatnonzero(index == k)),
                                   registration=result.registration)) for k, key in enumerate(keys)}
    return line


def tiago(markers=("1",)) -> dict:
    model = load_model(str(DATA / "tiago" / "tiago_48_schunk.urdf"), ["wrist_ft_tool_link"])
    fit = read_csv(TIAGO_FIT, prismatic_joints=["torso_lift_joint"], markers=list(markers))
    held_out = read_csv(TIAGO_VALIDATE, prismatic_joints=["torso_lift_joint"], markers=list(markers))
    name = "tiago" if len(markers) == 1 else f"tiago_{len(markers)}_markers"
    return run(name, model, fit, held_out, IdentifyOptions(noise_m=1e-3), per_marker=len(markers) > 1)


def split(data, n_held_out: int, seed: int = 0):
    order = np.random.default_rng(seed).permutation(len(data))
    return data.subset(np.sort(order[n_held_out:])), data.subset(np.sort(order[:n_held_out]))


def talos() -> dict:
    model = load_model(str(DATA / "talos" / "talos_full_v2.urdf"), ["gripper_left_base_link"])
    fit, held_out = split(read_csv(DATA / "talos" / "talos_left_arm_02_10_contact.csv"), 20)
    return run("talos", model, fit, held_out, IdentifyOptions(noise_m=1e-3))


def tiago_pro() -> dict:
    model = load_model(str(DATA / "tiago_pro" / "tiago_pro_right_arm_kinematics.urdf"),
                       ["gripper_right_pal_atc_base_link"])
    data = read_csv(DATA / "tiago_pro" / "calibration_samples_20260805_1246.csv", prismatic_joints=["torso_lift_joint"])
    fit, held_out = split(data, 12)
    return run("tiago_pro", model, fit, held_out, IdentifyOptions(noise_m=3e-3, noise_rad=2e-2))


PROTOCOLS = {"tiago": tiago, "tiago_4_markers": lambda: tiago(("1", "2", "3", "4")), "talos": talos,
             "tiago_pro": tiago_pro}


def main(names) -> int:
    for name in names or PROTOCOLS:
        if name not in PROTOCOLS:
            print(f"unknown protocol {name!r}; known: {', '.join(PROTOCOLS)}", file=sys.stderr)
            return 2
        print(json.dumps(PROTOCOLS[name]()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
