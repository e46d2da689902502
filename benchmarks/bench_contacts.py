"""Calibration from contacts alone (issue 18), simulated: the figures of each case against its
target, one JSON line per case and seed. Asserts nothing.

* flush: UR10 and Panda, 3 unknown planes (each through a random tool pose, facing the tool), 30
  flush contacts each fitted and 10 more held out; the tool point is unknown (10-20 mm off the
  flange axis, 100 mm along it). Each touch meets its plane displaced by N(0, 0.02 mm) along the
  normal and tilted by N(0, 0.1 mrad) about two axes: that is the contact noise. The truth has 1 mm
  / 1 mrad errors on every joint origin.
* sockets: Panda, 4 unknown fixed points touched from 12 orientations each (9 fitted, 3 held
  out), each touch off by N(0, 0.02 mm) per axis.
* time: 100 flush contacts on TALOS's 15 joints from the left sole to the left gripper.

Figures: held-out RMS residual over the truth's own (the noise the held-out rows carry) and over
that of the same fit started from the truth (what least squares on these rows achieves); the FK
error of the tool frame's origin, after a rigid registration, of the error the data can see (the
calibration's parameters minus the truth's, with the components along the directions the result
names unidentifiable taken out: what is left is what the data were meant to fix); the largest
joint-origin change; each seen parameter within 3 std of the truth (sockets).

    python benchmarks/bench_contacts.py            # about a minute
    python benchmarks/bench_contacts.py --seeds 2 --only flush
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from modcal_pin import IdentifyOptions, error_layout, load_model
from modcal_pin.engine.contact_fit import (
    ContactProblem,
    ContactResult,
    contact_residuals,
    identify_contacts,
)
from modcal_pin.engine.error_geometry import ErrorParameters, apply_errors
from modcal_pin.measurements.contacts import ContactSet
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.contact_campaign import Campaign, contact_campaign
from modcal_pin.planning.contact_simulation import plane_contacts, random_plane
from modcal_pin.planning.simulate import random_errors

NOISE_M, NOISE_RAD = 2e-5, 1e-4
ROBOTS = {"ur10": "tool0", "panda": "panda_hand_tcp"}


def split(contacts: ContactSet, fitted: int) -> tuple[ContactSet, ContactSet]:
    """The first ``fitted`` touches of each target, and the rest."""
    rows: dict[str, list[int]] = {}
    for row, target in enumerate(contacts.targets):
        rows.setdefault(target, []).append(row)
    keep = [r for part in rows.values() for r in part[:fitted]]
    rest = [r for part in rows.values() for r in part[fitted:]]
    return contacts.subset(keep), contacts.subset(rest)


def seen_fk_error_mm(model, truth_errors: ErrorParameters, result: ContactResult, rng) -> float:
    """The RMS FK error [mm] of the tool frame's origin after a rigid registration, of the
    calibration's error with its unidentifiable directions taken out."""
    full, robot = result.full_layout, ~result.full_layout.is_registration
    error = np.zeros(full.size)
    error[robot] = result.fit.parameters.values - truth_errors.values
    null = result.null_space
    if null.size:
        basis = np.linalg.qr(null.T)[0]  # (n, d): the unseen directions, orthonormal in SI
        error -= basis @ (basis.T @ error)
    moved = apply_errors(model, ErrorParameters(result.fit.layout, error[robot]))
    values = random_configurations(model, 300, rng)
    a = moved.frame_placements(values)[:, :3, 3]
    b = model.frame_placements(values)[:, :3, 3]
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    U, _, Vt = np.linalg.svd(b.T @ a)
    R = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    return float(np.sqrt(np.mean(np.sum((b - a @ R.T) ** 2, axis=1))) * 1e3)


def largest_change(result: ContactResult) -> tuple[float, float]:
    """The largest joint-origin translation [mm] and rotation [mrad] of the calibration."""
    fit = result.fit
    moves = [
        (
            np.linalg.norm(fit.parameters.values[sl][:3]),
            np.linalg.norm(fit.parameters.values[sl][3:6]),
        )
        for b, sl in zip(fit.layout.blocks, fit.layout.slices)
        if b.is_geometry
    ]
    return max(m for m, _ in moves) * 1e3, max(r for _, r in moves) * 1e3


def flush_case(robot: str, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    model = load_model(robot, [ROBOTS[robot]])
    layout = error_layout(model)
    errors = random_errors(layout, rng, 1e-3, 1e-3, 0.0)
    truth = apply_errors(model, errors)
    marker = np.r_[rng.uniform(-0.02, 0.02, 2), 0.1]
    contacts, targets = contact_campaign(
        truth, Campaign("flush", 3, 40, NOISE_M, NOISE_RAD, tuple(marker)), rng
    )
    train, held = split(contacts, 30)
    result = identify_contacts(ContactProblem(model, train, layout))
    ideal = identify_contacts(ContactProblem(truth, train, layout))  # the fit from the truth
    truth_fit = _truth_result(truth, targets["planes"], {}, marker)
    after, floor = contact_residuals(result, held), contact_residuals(truth_fit, held)
    best = contact_residuals(ideal, held)["flush"]
    move_mm, turn_mrad = largest_change(result)
    return {
        "case": f"flush {robot}",
        "seed": seed,
        "held_out_distance_x_noise": after["flush"]["rms_m"] / floor["flush"]["rms_m"],
        "held_out_tilt_x_noise": after["flush"]["rms_rad"] / floor["flush"]["rms_rad"],
        "held_out_distance_x_ideal": after["flush"]["rms_m"] / best["rms_m"],
        "held_out_tilt_x_ideal": after["flush"]["rms_rad"] / best["rms_rad"],
        "seen_fk_error_mm": seen_fk_error_mm(model, errors, result, rng),
        "largest_origin_change": [move_mm, turn_mrad],
        "unidentifiable": len(result.unidentifiable),
        "examples": [c.text for c in result.unidentifiable if "tip:" in c.text][:3],
        "time_s": result.convergence["time_s"],
    }


def _truth_result(truth, planes: dict, points: dict, marker) -> ContactResult:
    """A result holding the truth: its robot, planes and points (as the campaign gives them) and
    tool point."""
    from modcal_pin.engine.result import RobotFit

    layout = error_layout(truth)
    zeros = ErrorParameters.zeros(layout)
    fit = RobotFit(truth, truth, layout, zeros, zeros.values, zeros.values > 0, (), np.zeros(0))
    markers = {truth.frames[0]: {"xyz": list(marker), "matrix": _translation(marker).tolist()}}
    targets = {"planes": planes, "points": points, "markers": markers}
    return ContactResult(
        fit,
        planes,
        points,
        markers,
        {},
        (),
        {},
        {},
        0,
        0,
        layout,
        np.zeros((0, layout.size)),
        np.zeros((layout.size, layout.size)),  # the truth: known exactly
        {},  # no rows fitted
        targets,
    )


def _translation(xyz) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


def socket_case(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    model = load_model("panda", [ROBOTS["panda"]])
    layout = error_layout(model)
    errors = random_errors(layout, rng, 1e-3, 1e-3, 0.0)
    truth = apply_errors(model, errors)
    marker = np.r_[rng.uniform(-0.02, 0.02, 2), 0.05]
    contacts, targets = contact_campaign(
        truth, Campaign("point", 4, 12, NOISE_M, 0.0, tuple(marker)), rng
    )
    train, held = split(contacts, 9)
    result = identify_contacts(ContactProblem(model, train, layout))
    ideal = identify_contacts(ContactProblem(truth, train, layout))
    after, best = contact_residuals(result, held), contact_residuals(ideal, held)
    floor = contact_residuals(_truth_result(truth, {}, targets["points"], marker), held)
    seen = result.fit.identifiable
    z = np.abs(result.fit.parameters.values - errors.values)[seen] / result.fit.std[seen]
    return {
        "case": "sockets panda",
        "seed": seed,
        "held_out_x_noise": after["point"]["rms_m"] / floor["point"]["rms_m"],
        "held_out_x_ideal": after["point"]["rms_m"] / best["point"]["rms_m"],
        "seen_parameters": int(seen.sum()),
        "worst_z": float(z.max()) if z.size else None,
        "share_within_3_std": float(np.mean(z <= 3.0)) if z.size else None,
        "time_s": result.convergence["time_s"],
    }


def time_case(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    model = load_model("talos", ["gripper_left_base_link"]).seen_from("left_sole_link")
    layout = error_layout(model)
    truth = apply_errors(model, random_errors(layout, rng, 1e-3, 1e-3, 0.0))
    marker = np.array([0.0, 0.0, 0.05])
    plane = random_plane(truth, rng, marker)
    values = plane_contacts(truth, plane, 100, rng, marker, "-z")
    contacts = ContactSet(truth.joints, values, ("flush",) * 100, ("table",) * 100, ("-z",) * 100)
    problem = ContactProblem(model, contacts, layout)
    times = []
    for _ in range(3):
        started = time.perf_counter()
        identify_contacts(problem, IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD))
        times.append(time.perf_counter() - started)
    return {"case": "time talos 15 joints, 100 flush", "seed": seed, "time_s": min(times)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--only", choices=("flush", "sockets", "time"))
    args = parser.parse_args()
    for seed in range(args.seeds):
        if args.only in (None, "flush"):
            for robot in ROBOTS:
                print(json.dumps(flush_case(robot, seed)), flush=True)
        if args.only in (None, "sockets"):
            print(json.dumps(socket_case(seed)), flush=True)
        if args.only in (None, "time") and seed == 0:
            print(json.dumps(time_case(seed)), flush=True)


if __name__ == "__main__":
    main()
