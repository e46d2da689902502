"""Time per exact contact of ``modcal_pin.planning.contact_simulation``. Prints a table; asserts
nothing.

For the example-robot-data UR10 (tool0, 6 joints), Panda (panda_hand_tcp, 7 joints) and TALOS's
left hand seen from its left sole (15 joints, a chain between two frames of the robot), each kind
is drawn ``--contacts`` times against a target drawn by ``random_plane`` / ``random_point``
(TALOS: a table 0.8 m above the sole, normal along the sole's z): plane contacts, flush contacts
(tool -z along the normal), point contacts (``--contacts`` orientations of one point) and distance
pairs (0.3 m, ``--contacts`` pairs, per pair). The figure is the wall time of one call divided by
the contacts it returns (median of ``--repeats`` calls, each with its own seed), and the largest
constraint residual of all the calls, from the model's forward kinematics.

    .venv/bin/python benchmarks/bench_contact_simulation.py             # about half a minute
    .venv/bin/python benchmarks/bench_contact_simulation.py --contacts 10 --repeats 1
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

import numpy as np

from modcal_pin.planning.contact_simulation import (
    Plane,
    distance_pairs,
    plane_contacts,
    point_contacts,
    random_plane,
    random_point,
)
from modcal_pin.robot.loading import load_model

LENGTH_M = 0.3
logging.getLogger("modcal_pin").setLevel(logging.ERROR)  # spread warnings would break the table


def robots():
    yield "UR10", load_model("ur10", ["tool0"]), None
    yield "Panda", load_model("panda", ["panda_hand_tcp"]), None
    talos = load_model("talos", ["gripper_left_base_link"]).seen_from("left_sole_link")
    yield "TALOS sole->hand", talos, Plane(np.array([0.0, 0.0, 1.0]), 0.8)


def one_call(model, kind, n, rng, table):
    """(contacts returned, seconds, largest residual [m or rad]) of one call of ``kind``."""
    plane = table if table is not None else random_plane(model, rng)
    point = random_point(model, rng)
    start = time.perf_counter()
    if kind in ("plane", "flush"):
        values = plane_contacts(model, plane, n, rng, axis="-z" if kind == "flush" else None)
    elif kind == "point":
        values = point_contacts(model, point, n, rng)
    else:
        values = distance_pairs(model, n, LENGTH_M, rng)
    seconds = time.perf_counter() - start
    poses = model.frame_placements(values)
    p = poses[:, :3, 3]
    if kind == "plane":
        worst = np.abs(plane.signed_distance(p)).max()
    elif kind == "flush":
        tilt = np.linalg.norm(-poses[:, :3, 2] - plane.normal, axis=1)
        worst = max(np.abs(plane.signed_distance(p)).max(), tilt.max())
    elif kind == "point":
        worst = np.abs(p - point).max()
    else:
        worst = np.abs(np.linalg.norm(p[0::2] - p[1::2], axis=1) - LENGTH_M).max()
    count = len(values) // 2 if kind == "distance" else len(values)
    return count, seconds, worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--contacts", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"time per contact (median of {args.repeats} calls of {args.contacts} contacts each)")
    print(f"{'robot':<18}{'joints':>7}  {'kind':<9}{'ms/contact':>11}{'max residual':>14}")
    for name, model, table in robots():
        for kind in ("plane", "flush", "point", "distance"):
            per_contact, worst = [], 0.0
            for seed in range(args.repeats):
                rng = np.random.default_rng(seed)
                count, seconds, residual = one_call(model, kind, args.contacts, rng, table)
                per_contact.append(seconds / count)
                worst = max(worst, residual)
            ms = 1e3 * statistics.median(per_contact)
            print(f"{name:<18}{model.n_joints:>7}  {kind:<9}{ms:>11.2f}{worst:>14.1e}")


if __name__ == "__main__":
    main()
