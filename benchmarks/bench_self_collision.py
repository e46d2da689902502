"""Self-colliding poses in a pose plan, without and with the check, and what the check costs.
Prints tables; asserts nothing.

For each 6-joint modular arm (the catalog arm of ``examples/modular_6r.yaml`` and, when
timor-python is installed, the IMPROV arm of ``examples/timor/improv_arm_keyed.yaml``) and each
seed, ``plan_poses`` chooses 20 of 2,000 candidates (select-poses' defaults: criterion I, pose
data) once with ``self_collision=None`` (what select-poses did before the check: the same random
draws) and once with the default check (5 mm clearance). Each chosen set is then checked: how
many poses are in contact, how many come closer than 5 mm, and the deepest overlap (coal's signed
distance of the closest pair; negative is a penetration depth for these primitive shapes, 0 for a
mesh in contact).

The cost: the wall time of ``plan_poses`` with 5,000 candidates with and without the check
(median of ``--repeats``), and the check's time per configuration (2,000 random ones) for each
arm, the UR10 and the Panda (collision meshes).

    .venv/bin/python benchmarks/bench_self_collision.py            # about a minute
    .venv/bin/python benchmarks/bench_self_collision.py --seeds 3 --repeats 1
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from modcal_pin import error_layout, load_model
from modcal_pin.assembly.compiler import aim_to_urdf
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.plans import PlanOptions, plan_poses
from modcal_pin.robot.collisions import CollisionRule, SelfCollisions

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
ARMS = {
    "catalog 6R": (EXAMPLES / "modular_6r.yaml", "flange_ee"),
    "IMPROV 6R": (EXAMPLES / "timor" / "improv_arm_keyed.yaml", "hand.12.12_distal_connector"),
}


def compiled(folder: Path, name: str):
    path, tool = ARMS[name]
    urdf = folder / f"{path.stem}.urdf"
    urdf.write_text(aim_to_urdf(path).urdf)
    return load_model(urdf, [tool])


def colliding_figures(model, values: np.ndarray) -> tuple[int, int, float]:
    """How many of ``values`` are in contact, how many within 5 mm, the deepest overlap [mm]."""
    contact = SelfCollisions.of(model, CollisionRule(0.0))
    near = SelfCollisions.of(model, CollisionRule(0.005))
    touching = contact.colliding(values)
    closest = [c.distance_m for c in contact.closest(values[touching])]
    deepest = -min(closest) * 1e3 if closest else 0.0
    return int(touching.sum()), int(near.colliding(values).sum()), deepest


def plan(model, options: PlanOptions, seed: int, k: int = 20):
    layout = error_layout(model)
    return plan_poses(model, layout, k, np.random.default_rng(seed), None, options)


def plans_table(models: dict, seeds: int) -> None:
    print("20 poses chosen of 2,000 candidates (select-poses' defaults), per seed:")
    print(f"{'arm':<12} {'check':<9} {'in contact':>12} {'within 5 mm':>12} {'deepest mm':>11}")
    for name, model in models.items():
        for label, rule in (("none", None), ("5 mm", CollisionRule())):
            rows = [
                colliding_figures(
                    model, plan(model, PlanOptions(self_collision=rule, table=()), s).values
                )
                for s in range(seeds)
            ]
            contact = "/".join(str(r[0]) for r in rows)
            near = "/".join(str(r[1]) for r in rows)
            deepest = max(r[2] for r in rows)
            print(f"{name:<12} {label:<9} {contact:>12} {near:>12} {deepest:>11.1f}")


def timing_table(models: dict, repeats: int) -> None:
    print("\nplan_poses with 5,000 candidates (median wall time of", repeats, "runs):")
    print(f"{'arm':<12} {'no check s':>11} {'checked s':>10} {'added s':>8}")
    for name, model in models.items():
        base = PlanOptions(n_candidates=5000, table=())
        times = {}
        for label, options in (("none", replace(base, self_collision=None)), ("5 mm", base)):
            runs = []
            for _ in range(repeats):
                started = time.perf_counter()
                plan(model, options, 0)
                runs.append(time.perf_counter() - started)
            times[label] = statistics.median(runs)
        added = times["5 mm"] - times["none"]
        print(f"{name:<12} {times['none']:>11.2f} {times['5 mm']:>10.2f} {added:>8.2f}")


def cost_table(models: dict) -> None:
    print("\nthe check alone, per configuration (2,000 random configurations):")
    print(f"{'robot':<12} {'pairs':>6} {'build ms':>9} {'us/config':>10} {'colliding':>10}")
    robots = dict(models)
    robots["UR10"] = load_model("ur10", ["tool0"])
    robots["Panda"] = load_model("panda", ["panda_hand"])
    for name, model in robots.items():
        started = time.perf_counter()
        check = SelfCollisions.of(model)
        build = time.perf_counter() - started
        values = random_configurations(model, 2000, np.random.default_rng(0))
        started = time.perf_counter()
        colliding = check.colliding(values)
        per = (time.perf_counter() - started) / len(values)
        print(
            f"{name:<12} {len(check.pairs):>6} {build * 1e3:>9.1f} {per * 1e6:>10.1f} "
            f"{colliding.mean():>9.1%}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    names = [n for n in ARMS if n != "IMPROV 6R" or importlib.util.find_spec("timor")]
    with tempfile.TemporaryDirectory() as folder:
        models = {name: compiled(Path(folder), name) for name in names}
        plans_table(models, args.seeds)
        timing_table(models, args.repeats)
        cost_table(models)


if __name__ == "__main__":
    main()
