"""Calibrate a robot from plane contacts alone: MATE, a 3-joint arm, touching three planes.

The recording (examples/data/mate/README.md): 10 postures touching each of three planes, one of
constant x, one of constant y and one of constant z in the frame the data were taken in, the
joint readings in degrees. That frame is not the URDF's (the nominal tool points sit about 0.6 m
from the planes' stated coordinates), so the planes are estimated with the robot: each plane's
height and tilts, and the tool point on the end effector. The script prints one JSON line per
step: the plane residuals before (the nominal robot, planes and tool point fitted to it) and
after, what the contacts identify and cannot see, and, on the ten full poses of
``transformed_poses.csv`` (another recording of the same arm, in yet another frame: registered
to each model first, a rigid transform and a tool offset), the position error of the nominal and
of the calibrated robot.

    python examples/contacts.py
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from modcal_pin import (
    IdentifyOptions,
    MeasurementSet,
    Problem,
    error_layout,
    identify,
    load_model,
)
from modcal_pin.engine.contact_fit import ContactProblem, contact_residuals, identify_contacts
from modcal_pin.engine.error_model import ErrorLayout
from modcal_pin.measurements.contacts import ContactSet

DATA = Path(__file__).parent / "data" / "mate"
JOINTS = ("q_1", "q_2", "q_3")


def plane_contacts(rows: slice = slice(None)) -> ContactSet:
    """The touches of the three planes (rows ``rows`` of each file), joint readings in rad."""
    values, targets = [], []
    for axis in "xyz":
        with open(DATA / f"10_points_{axis}.csv", encoding="utf-8") as handle:
            for row in list(csv.DictReader(handle))[rows]:
                values.append([np.radians(float(row[j])) for j in JOINTS])
                targets.append(axis)
    return ContactSet(JOINTS, np.array(values), ("plane",) * len(targets), tuple(targets))


def full_poses() -> MeasurementSet:
    """The ten full poses' positions [m] and joint readings [rad]."""
    with open(DATA / "transformed_poses.csv", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    values = np.radians([[float(r[j]) for j in JOINTS] for r in rows])
    positions = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in rows])
    return MeasurementSet(JOINTS, values, positions)


def registered_error_mm(model, poses: MeasurementSet) -> float:
    """The RMS position error [mm] of ``model`` on ``poses`` once their frame and the tool point
    are fitted to it (the robot kept)."""
    fitted = identify(Problem(model, poses, ErrorLayout(()), measure="position"))
    return round(fitted.statistics.after.rms_position_m * 1e3, 3)


def _mm(figures: dict) -> dict:
    return {kind: round(value["rms_m"] * 1e3, 4) for kind, value in figures.items()}


def main() -> None:
    model = load_model(str(DATA / "mate.urdf"), ["end_effector"])
    layout = error_layout(model)
    options = IdentifyOptions()
    everything = identify_contacts(ContactProblem(model, plane_contacts(), layout), options)
    print(
        json.dumps(
            {
                "step": "all 30 touches",
                "plane_rms_mm": {
                    moment: _mm({k: v[moment] for k, v in everything.residuals.items()})
                    for moment in ("before", "after")
                },
                "n_identifiable": everything.n_identifiable,
                "n_equations": everything.n_equations,
                "n_unidentifiable": len(everything.unidentifiable),
                "planes": everything.planes,
                "tool_point_m": everything.markers,
            }
        )
    )
    fitted = identify_contacts(ContactProblem(model, plane_contacts(slice(0, 7)), layout), options)
    held_out = contact_residuals(fitted, plane_contacts(slice(7, 10)))
    poses = full_poses()
    print(
        json.dumps(
            {
                "step": "7 touches per plane fitted, 3 held out",
                "held_out_plane_rms_mm": _mm(held_out),
                "fitted_plane_rms_mm": _mm({k: v["after"] for k, v in fitted.residuals.items()}),
                "full_poses_registered_rms_mm": {
                    "nominal": registered_error_mm(model, poses),
                    "calibrated": registered_error_mm(everything.fit.calibrated, poses),
                },
            }
        )
    )


if __name__ == "__main__":
    main()
