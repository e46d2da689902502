"""Planned touches against random ones (issue 18): does ``select-poses --contacts`` choose touches
that a calibration from contacts identifies more from, and predicts better with?

Per case and seed: a true robot (1 mm / 1 mrad errors on every joint origin) and a tool point
10-20 mm off the flange axis (100 mm along it for flush, 50 mm for sockets); targets drawn on the
NOMINAL robot as ``select-poses`` draws them (flush: 3 planes; sockets: 4 fixed points on Panda);
candidates found by IK on the nominal robot. K touches are chosen by each criterion (count first,
then I or D), and RANDOM_SETS sets of K are drawn from the same candidates (3 per socket kept).
Every set is then made by the true robot (``planning.contact_rehearsal``, as ``simulate
--contacts --configurations --plan`` does): from each planned configuration it moves to the
nearest touch of the target where the noise puts it (0.02 mm along the normal, 0.1 mrad tilt;
sockets 0.02 mm per axis) and the joints are read. Each set is fitted
(:func:`~modcal_pin.engine.contact_fit.identify_contacts`, noise estimated) and scored on 40
held-out touches of the same targets (random candidates, made the same way):

* ``fit dirs``: directions the fit identified (``n_identifiable``); ``plan dirs``: what the plan
  predicted for the set;
* ``targets``: the targets the set touches (a set that misses one is scored on the others);
* ``held-out``: the held-out RMS contact distance [mm] (and tilt [mrad] for flush);
* ``seen FK``: the FK error [mm] of the tool frame after a rigid registration, within the
  directions the fit identified (``bench_contacts.seen_fk_error_mm``);
* ``pred FK``: the plan's predicted FK error [mm] of the set.

    python benchmarks/bench_contact_planning.py                 # about 6 minutes
    python benchmarks/bench_contact_planning.py --seeds 2 --only flush-ur10 --choose 30
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_contacts import NOISE_M, NOISE_RAD, seen_fk_error_mm  # noqa: E402

from modcal_pin import error_layout, load_model  # noqa: E402
from modcal_pin.engine.contact_fit import (  # noqa: E402
    ContactProblem,
    contact_residuals,
    identify_contacts,
)
from modcal_pin.engine.error_geometry import apply_errors  # noqa: E402
from modcal_pin.measurements.contacts import ContactSet  # noqa: E402
from modcal_pin.planning.contact_design import (  # noqa: E402
    ContactDesign,
    identified_directions,
)
from modcal_pin.planning.contact_plans import (  # noqa: E402
    ContactPlanOptions,
    candidate_touches,
    drawn_targets,
)
from modcal_pin.planning.contact_rehearsal import rehearse  # noqa: E402
from modcal_pin.planning.contact_selection import ContactSelector  # noqa: E402
from modcal_pin.planning.pose_selection import Selector  # noqa: E402
from modcal_pin.planning.simulate import random_errors  # noqa: E402

RANDOM_SETS = 5
HELD_OUT = 40
CASES = {
    "flush-ur10": ("ur10", "tool0", "flush", 3, 0.1),
    "flush-panda": ("panda", "panda_hand_tcp", "flush", 3, 0.1),
    "sockets-panda": ("panda", "panda_hand_tcp", "point", 4, 0.05),
}


def made_by(truth, touches: ContactSet, targets, marker, rng) -> ContactSet:
    """The planned touches as the true robot makes them (:func:`rehearse`, the contact noise)."""
    return rehearse(truth, touches, targets, marker, (NOISE_M, NOISE_RAD), rng)


def scored(model, layout, errors, made: ContactSet, held: ContactSet, rng) -> dict:
    """The fit of ``made`` and its figures on ``held``."""
    result = identify_contacts(ContactProblem(model, made, layout))
    kind = made.kinds[0]
    touched = [r for r, t in enumerate(held.targets) if t in set(made.targets)]
    after = contact_residuals(result, held.subset(touched))[kind]  # the targets it touched
    return {
        "fit": result.n_identifiable,
        "held_mm": after["rms_m"] * 1e3,
        "held_mrad": after.get("rms_rad", np.nan) * 1e3,
        "fk_mm": seen_fk_error_mm(model, errors, result, rng),
    }


def case(name: str, seed: int, k: int, criteria: tuple[str, ...]) -> list[dict]:
    robot, tool, kind, n_targets, along = CASES[name]
    rng = np.random.default_rng(seed)
    model = load_model(robot, [tool])
    layout = error_layout(model)
    errors = random_errors(layout, rng, 1e-3, 1e-3, 0.0)
    truth = apply_errors(model, errors)
    marker = np.r_[rng.uniform(-0.02, 0.02, 2), along]
    targets = drawn_targets(model, kind, n_targets, rng, marker)
    options = ContactPlanOptions(marker=tuple(marker), noise=(NOISE_M, NOISE_RAD))
    pool = candidate_touches(model, targets, 600, rng, (marker, None))
    design = ContactDesign(
        model, pool, layout, (False, marker, targets.known_targets()), options.noise
    )
    names = list(dict.fromkeys(pool.targets))
    groups = np.array([names.index(t) for t in pool.targets])
    minimum = {g: 3 for g in range(len(names))} if kind == "point" else {}
    held_rows = rng.choice(design.size, HELD_OUT, replace=False)
    held = made_by(truth, pool.subset(held_rows), targets, marker, rng)
    sets = {}
    for criterion in criteria:
        selection = ContactSelector(design, criterion, groups, minimum).select(k)
        sets[f"chosen {criterion}"] = [selection.chosen]
    plain = _plain_d(design, k)
    if all(np.sum(groups[plain] == g) >= m for g, m in minimum.items()):
        sets["plain D"] = [plain]
    else:  # a fixed point touched fewer than 3 times: calibrate refuses the file
        print(f"{name} seed {seed} K={k}: plain D leaves a fixed point with < 3 touches")
    others = np.setdiff1d(np.arange(design.size), held_rows)
    sets["random"] = [_random(others, groups, minimum, k, rng) for _ in range(RANDOM_SETS)]
    out = []
    for label, members in sets.items():
        for chosen in members:
            predicted = design.predict(chosen)
            made = made_by(truth, pool.subset(np.sort(chosen)), targets, marker, rng)
            figures = scored(model, layout, errors, made, held, rng)
            out.append(
                {
                    "case": name,
                    "seed": seed,
                    "set": label,
                    "targets": len(set(made.targets)),
                    "plan": predicted.identified.count,
                    "pred_fk_mm": predicted.fk_rms_m * 1e3,
                    **figures,
                }
            )
    return out


def _plain_d(design: ContactDesign, k: int) -> np.ndarray:
    """The earlier criterion, for comparison: D-optimal (log det) in the candidates' numerically
    identifiable subspace by the tracker's :class:`Selector`, directions not counted."""
    found = identified_directions(
        design.information(np.arange(design.size)), design.is_registration, 0.0
    )
    rows = design.candidate_rows @ found.basis
    return Selector(rows, found.registration, "D").select(k).chosen


def _random(rows: np.ndarray, groups: np.ndarray, minimum: dict, k: int, rng) -> np.ndarray:
    """``k`` random rows of ``rows``, each target's minimum held."""
    first = [
        int(r)
        for g, m in minimum.items()
        for r in rng.choice(rows[groups[rows] == g], m, replace=False)
    ]
    rest = rng.choice(np.setdiff1d(rows, first), k - len(first), replace=False)
    return np.concatenate([first, rest]).astype(int)


def table(rows: list[dict], k: int) -> None:
    """Means over seeds (random: over its sets too), one line per case and set."""
    print(f"\nK = {k} touches; means over seeds (random: {RANDOM_SETS} sets per seed)")
    print(
        f"{'case':<14} {'set':<10} {'targets':>7} {'fit dirs':>8} {'plan dirs':>9} "
        f"{'held-out mm':>11} "
        f"{'tilt mrad':>9} {'seen FK mm':>10} {'pred FK mm':>10} {'min fit dirs':>12}"
    )
    for name in dict.fromkeys(r["case"] for r in rows):
        for label in dict.fromkeys(r["set"] for r in rows):
            group = [r for r in rows if r["case"] == name and r["set"] == label]
            if not group:
                continue

            def mean(key: str, group: list = group) -> float:
                return float(np.mean([r[key] for r in group]))

            print(
                f"{name:<14} {label:<10} {mean('targets'):>7.1f} {mean('fit'):>8.1f} "
                f"{mean('plan'):>9.1f} "
                f"{mean('held_mm'):>11.5f} {mean('held_mrad'):>9.4f} {mean('fk_mm'):>10.4f} "
                f"{mean('pred_fk_mm'):>10.4f} {min(r['fit'] for r in group):>12d}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--choose", default="15,30", help="set sizes K, comma-separated")
    parser.add_argument("--only", choices=tuple(CASES))
    parser.add_argument("--criteria", default="I,D")
    args = parser.parse_args()
    criteria = tuple(c.strip() for c in args.criteria.split(",") if c.strip())
    sizes = [int(v) for v in args.choose.split(",") if v.strip()]
    rows: dict[int, list[dict]] = {k: [] for k in sizes}
    for k in sizes:
        for name in CASES if args.only is None else (args.only,):
            for seed in range(args.seeds):
                for row in case(name, seed, k, criteria):
                    text = " ".join(
                        f"{key}={v:.5g}" if isinstance(v, float) else f"{key}={v}"
                        for key, v in row.items()
                    )
                    print(f"K={k} {text}", flush=True)
                    rows[k].append(row)
    for k in sizes:
        table(rows[k], k)


if __name__ == "__main__":
    main()
