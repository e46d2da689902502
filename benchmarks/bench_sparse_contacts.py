"""Contact calibrations with few equations per direction, or far from their fit (issue 18): the
cases where judging directions at the residuals alone left the robot at its nominal. One JSON
line per case and seed; asserts nothing.

* humanoid: TALOS from the left sole to the left gripper (15 joints), one unknown table touched
  flush 34 times (25 fitted, 9 held out), each touch off by N(0, 0.5 mm) along the normal and
  N(0, 1 mrad) in tilt; the truth's joint-origin errors are 1 mm / 1 mrad, then 5 mm / 5 mrad
  (a humanoid's real errors are of that size: the nominal's held-out distance is then 15-20 mm).
  75 equations for 111 parameters.
* few: Panda, 3 unknown planes, 5 flush touches each fitted and 5 held out (45 equations for 61
  parameters), 0.02 mm / 0.1 mrad noise, 1 mm / 1 mrad errors.
* hands: the humanoid with both hands, each on a table of its own (5 mm / 5 mrad errors, noise
  as above): one fit of both chains, the legs and torso shared, against each hand's chain alone.

Figures: the directions identified; the held-out RMS distance of the nominal robot (its planes
and tool point fitted to it), of the calibration, of the same fit started from the truth (what
least squares on these rows achieves), and of the truth itself (the noise); the identification
time.

    python benchmarks/bench_sparse_contacts.py            # about a minute
    python benchmarks/bench_sparse_contacts.py --seeds 5 --only humanoid
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from bench_contacts import _truth_result, split

from modcal_pin import error_layout, load_model
from modcal_pin.engine.contact_fit import ContactProblem, contact_residuals, identify_contacts
from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.measurements.contacts import ContactSet
from modcal_pin.planning.contact_campaign import Campaign, contact_campaign
from modcal_pin.planning.simulate import random_errors

CASES = {
    "humanoid": dict(
        robot="talos",
        tool="gripper_left_base_link",
        base="left_sole_link",
        campaign=Campaign("flush", 1, 34, 5e-4, 1e-3, (0.0, 0.0, 0.05)),
        fitted=25,
        errors=((1e-3, 1e-3), (5e-3, 5e-3)),
    ),
    "few": dict(
        robot="panda",
        tool="panda_hand_tcp",
        base=None,
        campaign=Campaign("flush", 3, 10, 2e-5, 1e-4, (0.01, 0.02, 0.08)),
        fitted=5,
        errors=((1e-3, 1e-3),),
    ),
}


def case(name: str, error: tuple[float, float], seed: int) -> dict:
    spec = CASES[name]
    rng = np.random.default_rng(seed)
    model = load_model(spec["robot"], [spec["tool"]]).seen_from(spec["base"])
    layout = error_layout(model)
    truth = apply_errors(model, random_errors(layout, rng, *error, 0.0))
    campaign = spec["campaign"]
    contacts, targets = contact_campaign(truth, campaign, rng)
    train, held = split(contacts, spec["fitted"])
    result = identify_contacts(ContactProblem(model, train, layout))
    ideal = identify_contacts(ContactProblem(truth, train, layout))
    floor = _truth_result(truth, targets["planes"], {}, np.array(campaign.marker))

    def held_mm(fit, moment: str = "after") -> float:
        return round(contact_residuals(fit, held, moment)["flush"]["rms_m"] * 1e3, 4)

    return {
        "case": f"{name} {spec['robot']}",
        "errors_mm_mrad": [error[0] * 1e3, error[1] * 1e3],
        "seed": seed,
        "equations": result.n_equations,
        "directions": result.n_identifiable,
        "held_out_distance_mm": {
            "nominal": held_mm(result, "before"),
            "calibrated": held_mm(result),
            "ideal": held_mm(ideal),
            "noise": held_mm(floor),
        },
        "time_s": round(result.convergence["time_s"], 3),
    }


HANDS = ("gripper_left_base_link", "gripper_right_base_link")


def both_hands_case(seed: int) -> dict:
    """TALOS on its left sole, each hand touching a table of its own 34 times (25 fitted, 9 held
    out), 5 mm / 5 mrad errors: one fit of both hands (the legs and torso shared) against a fit
    of each hand's chain alone, held out per hand."""
    rng = np.random.default_rng(seed)
    model = load_model("talos", list(HANDS)).seen_from("left_sole_link")
    layout = error_layout(model)
    truth = apply_errors(model, random_errors(layout, rng, 5e-3, 5e-3, 0.0))
    campaign = Campaign("flush", 1, 34, 5e-4, 1e-3, (0.0, 0.0, 0.05))
    contacts, _ = contact_campaign(truth, campaign, rng)
    train, held = split(contacts, 25)
    shared = identify_contacts(ContactProblem(model, train, layout))
    out: dict = {"case": "both hands talos", "seed": seed, "held_out_distance_mm": {}}
    for hand in HANDS:
        alone_model = load_model("talos", [hand]).seen_from("left_sole_link")
        fit_rows, held_rows = (_rows_of(part, hand, alone_model) for part in (train, held))
        alone = identify_contacts(ContactProblem(alone_model, fit_rows, error_layout(alone_model)))
        mine = held.subset(np.flatnonzero(np.array(held.frames) == hand))
        out["held_out_distance_mm"][hand] = {
            "shared": round(contact_residuals(shared, mine)["flush"]["rms_m"] * 1e3, 3),
            "alone": round(contact_residuals(alone, held_rows)["flush"]["rms_m"] * 1e3, 3),
        }
    return out


def _rows_of(contacts: ContactSet, frame: str, model) -> ContactSet:
    """The rows of ``frame``, with ``model``'s joint columns and no frame column."""
    rows = np.flatnonzero(np.array(contacts.frames) == frame)
    columns = [contacts.joint_names.index(j) for j in model.joints]
    return ContactSet(
        model.joints,
        np.asarray(contacts.joint_values)[np.ix_(rows, columns)],
        tuple(contacts.kinds[i] for i in rows),
        tuple(contacts.targets[i] for i in rows),
        tuple(contacts.axes[i] for i in rows),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--only", choices=(*CASES, "hands"))
    args = parser.parse_args()
    for seed in range(args.seeds):
        for name, spec in CASES.items():
            if args.only in (None, name):
                for error in spec["errors"]:
                    print(json.dumps(case(name, error, seed)), flush=True)
        if args.only in (None, "hands"):
            print(json.dumps(both_hands_case(seed)), flush=True)


if __name__ == "__main__":
    main()
