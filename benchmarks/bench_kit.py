"""Kit calibration figures: robust losses, unknown markers per mounting, scale, and the verdict.

Every campaign is simulated: a pool of module and connector instances (Lr1 revolute modules R,
Lc1 cubes C, Jr1 connectors J, Jv1 fixed connectors V) with a random true kit (1 mm / 1 mrad on
every socket and connector, 1 mrad joint offsets), assembled as the chain R-J-C-V-R-J-C-V-R-J-C
in random instance orders, each order mounted in its own random device frame and measured in
full poses (0.05 mm / 0.1 mrad). An order never measured is compiled from the calibrated kit;
only its registration is fitted, on 20 poses, and it is scored on 100 held-out poses beside the
truth (the noise floor).

    python benchmarks/bench_kit.py                 # every figure
    python benchmarks/bench_kit.py --only verdict  # outliers | markers | scale | verdict
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import numpy as np

from modcal_pin import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.assembly.aim_files import load_assembly
from modcal_pin.assembly.catalog import load_catalog
from modcal_pin.engine.error_model import ErrorLayout
from modcal_pin.engine.priors import Tolerances
from modcal_pin.engine.registration import kabsch
from modcal_pin.kit.compile import compile_with_kit, predictability
from modcal_pin.kit.fit import KitProblem, calibrate_kit
from modcal_pin.kit.kit_file import Kit, kit_yaml
from modcal_pin.kit.parameterisation import KitMeasurements
from modcal_pin.kit.simulate import Mounting, random_kit, simulate_mounting
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import exp6

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "kit"
CATALOG = load_catalog()
TYPES = {"R": "Lr1", "C": "Lc1", "J": "Jr1", "V": "Jv1"}
SLOTS = {"R": 3, "C": 3, "J": 3, "V": 2}
NOISE_M, NOISE_RAD = 5e-5, 1e-4
TOLERANCES = Tolerances(1e-3, 1e-3)  # what the kit's maker states: the truth's spread


def pool(per_kind: dict[str, int]) -> dict[str, list[str]]:
    """Instance serials per kind: ``{"R": 3, ...}`` -> ``{"R": ["R-001", ...], ...}``."""
    return {kind: [f"{kind}-{k + 1:03d}" for k in range(n)] for kind, n in per_kind.items()}


def chain_aim(name: str, order: dict[str, list[str]]) -> dict:
    """The keyed AIM of the chain R-J-C-V-R-J-C-V-R-J-C with the instances of ``order``."""
    modules, connections = {}, []
    for k in range(3):
        modules[f"r{k}"] = {"type": TYPES["R"], "serial": order["R"][k]}
        modules[f"c{k}"] = {"type": TYPES["C"], "serial": order["C"][k]}
        ports = {f"r{k}": "(z,x)", f"c{k}": "(-z,x)"}
        connections.append(
            {"name": f"j{k + 1}", "type": "Jr1", "serial": order["J"][k], "ports": ports}
        )
        if k < 2:
            ports = {f"c{k}": "(y,z)", f"r{k + 1}": "(-z,x)"}
            connections.append(
                {"name": f"v{k + 1}", "type": "Jv1", "serial": order["V"][k], "ports": ports}
            )
    return {"name": name, "modules": modules, "connections": connections}


def random_orders(serials: dict[str, list[str]], count: int, rng: np.random.Generator) -> list:
    """``count`` different assemblies, each drawing its instances from ``serials`` at random."""
    orders, seen = [], set()
    while len(orders) < count:
        order = {
            kind: [str(s) for s in rng.choice(serials[kind], SLOTS[kind], replace=False)]
            for kind in SLOTS
        }
        key = tuple(s for kind in SLOTS for s in order[kind])
        if key not in seen:
            seen.add(key)
            orders.append(load_assembly(chain_aim(f"order{len(orders) + 1}", order)))
    return orders


def random_device(rng: np.random.Generator) -> np.ndarray:
    return exp6(np.r_[rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi, 3)])


def random_marker(rng: np.random.Generator, low_m: float, high_m: float) -> np.ndarray:
    """A marker offset whose distance from the frame lies in [low_m, high_m], at a random tilt."""
    direction = rng.normal(size=3)
    return exp6(
        np.r_[
            direction / np.linalg.norm(direction) * rng.uniform(low_m, high_m),
            rng.normal(0, 0.3, 3),
        ]
    )


def measured(truth: Kit, orders, rng, poses: int = 25, marker=None) -> list[KitMeasurements]:
    """Every order mounted in its own device frame (and with ``marker(rng)``'s offset) and
    measured."""
    out = []
    for assembly in orders:
        mounting = Mounting(
            poses, NOISE_M, NOISE_RAD, random_device(rng), marker(rng) if marker else np.eye(4)
        )
        _, ka = compile_with_kit(assembly, CATALOG, Kit())
        out.append(KitMeasurements(ka, simulate_mounting(truth, assembly, CATALOG, mounting, rng)))
    return out


def held_out_ratio(kit: Kit, truth: Kit, target, rng, known_marker: bool, marker=None) -> float:
    """The target's held-out position RMS compiled from ``kit`` over the same compiled from the
    truth (the noise floor), each with only its registration fitted on 20 poses."""
    device = random_device(rng)
    offset = marker(rng) if marker else np.eye(4)
    fit, valid = (
        simulate_mounting(
            truth, target, CATALOG, Mounting(n, NOISE_M, NOISE_RAD, device, offset), rng
        )
        for n in (20, 100)
    )
    rms = []
    for source in (kit, truth):
        compiled, _ = compile_with_kit(target, CATALOG, source)
        model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
        options = IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD)
        registration = identify(
            Problem(model, fit, ErrorLayout(()), known_marker=known_marker), options
        )
        rms.append(evaluate(model, valid, "pose", registration.registration.fitted).rms_position_m)
    return rms[0] / rms[1]


def model_error(kit: Kit, truth: Kit, target, n: int = 200) -> float:
    """RMS over random configurations of the measured frames' position error of the assembly
    compiled from ``kit`` against the truth, after the best device frame (no noise) [m]."""
    positions = []
    for source in (kit, truth):
        compiled, _ = compile_with_kit(target, CATALOG, source)
        model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
        values = random_configurations(model, n, np.random.default_rng(7))
        positions.append(
            np.concatenate(
                [
                    model.frame_placements(values, np.full(n, k))[:, :3, 3]
                    for k in range(len(model.frames))
                ]
            )
        )
    G = kabsch(positions[0], positions[1])
    moved = positions[0] @ G[:3, :3].T + G[:3, 3]
    return float(np.sqrt(np.mean(np.sum((moved - positions[1]) ** 2, axis=1))))


def with_outliers(entry: KitMeasurements, share: float, size_m: float, rng) -> KitMeasurements:
    """``share`` of the rows moved ``size_m`` in a random direction."""
    data = entry.data
    rows = rng.choice(len(data), max(1, int(round(share * len(data)))), replace=False)
    positions = data.positions.copy()
    directions = rng.normal(size=(len(rows), 3))
    positions[rows] += size_m * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    moved = MeasurementSet(
        data.joint_names, data.joint_values, positions, data.rotations, data.frames
    )
    return KitMeasurements(entry.assembly, moved)


def example_orders() -> list:
    """The orders of examples/kit: 1-8 are measured there, 9 is predicted."""
    return [load_assembly(EXAMPLE / f"order{k}.yaml") for k in range(1, 10)]


def outliers(seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    serials = pool(SLOTS)
    orders = example_orders()
    truth = random_kit({s: TYPES[s[0]] for k in serials.values() for s in k}, CATALOG, rng)
    entries = [with_outliers(e, 0.03, 0.01, rng) for e in measured(truth, orders[:8], rng)]
    print("3 % outlier rows (+10 mm), 8 measured orders of 11 instances, the ninth predicted:")
    for loss in ("linear", "cauchy"):
        kit = calibrate_kit(
            KitProblem(tuple(entries), known_marker=True), IdentifyOptions(loss=loss)
        ).kit
        ratio = held_out_ratio(kit, truth, orders[8], np.random.default_rng(seed + 1), True)
        print(f"  loss {loss:7s}: held-out {ratio:.2f}x the noise floor")


def markers(seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    serials = pool(SLOTS)
    orders = random_orders(serials, 17, rng)
    truth = random_kit({s: TYPES[s[0]] for k in serials.values() for s in k}, CATALOG, rng)
    offset = lambda r: random_marker(r, 0.02, 0.05)  # noqa: E731
    entries = measured(truth, orders[:16], rng, marker=offset)
    print("markers 20-50 mm off the leaf frames, another per mounting, unknown:")
    for count in (8, 12, 16):
        fit = calibrate_kit(KitProblem(tuple(entries[:count])))
        ratio = held_out_ratio(
            fit.kit, truth, orders[16], np.random.default_rng(seed + 1), False, offset
        )
        print(
            f"  {count:2d} measured orders of 11 instances: held-out {ratio:.2f}x the noise floor "
            f"({len(fit.unidentifiable)} free combinations)"
        )


def scale(seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    serials = pool({"R": 10, "C": 10, "J": 10, "V": 10})
    orders = random_orders(serials, 30, rng)
    truth = random_kit({s: TYPES[s[0]] for k in serials.values() for s in k}, CATALOG, rng)
    entries = measured(truth, orders, rng)
    started = time.perf_counter()
    fit = calibrate_kit(KitProblem(tuple(entries), known_marker=True))
    fitted = time.perf_counter() - started
    started = time.perf_counter()
    text = kit_yaml(fit.kit)
    written = time.perf_counter() - started
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"scale: 40 instances in 30 assemblies x 25 full poses ({fit.layout.size} instance "
        f"parameters): fit {fitted:.2f} s, kit file {written:.2f} s ({len(text) / 1e6:.1f} MB), "
        f"peak memory {peak:.0f} MB (the whole process), {fit.iterations} iterations"
    )


def verdict(campaigns: int = 20, accuracy_m: float = 1e-4, seed: int = 0) -> None:
    """Over random campaigns (4-16 measured orders of a pool of 11-12 instances; 4 targets each,
    some with an instance never measured): is the verdict right about the achieved error?"""
    calls = []
    for c in range(campaigns):
        rng = np.random.default_rng(seed + 100 * c)
        serials = pool({"R": 3 + int(rng.integers(0, 2)), "C": 3, "J": 3, "V": 2})
        measured_count = int(rng.integers(4, 17))
        orders = random_orders(serials, measured_count + 4, rng)
        truth = random_kit({s: TYPES[s[0]] for k in serials.values() for s in k}, CATALOG, rng)
        entries = measured(truth, orders[:measured_count], rng)
        options = IdentifyOptions(tolerances=TOLERANCES)
        kit = calibrate_kit(KitProblem(tuple(entries), known_marker=True), options).kit
        for target in orders[measured_count:]:
            _, ka = compile_with_kit(target, CATALOG, kit)
            predicted = predictability(kit, ka, TOLERANCES).std_m
            calls.append((predicted, model_error(kit, truth, target), measured_count))
    predicted, achieved, _ = (np.array(x) for x in zip(*calls))
    yes = predicted <= accuracy_m
    hit = achieved[yes] <= 1.5 * accuracy_m
    miss = achieved[~yes] > accuracy_m
    print(
        f"verdict over {campaigns} campaigns, {len(calls)} unmeasured assemblies, accuracy "
        f"{accuracy_m * 1e3:g} mm (tolerances {TOLERANCES.tolerance_m * 1e3:g} mm / "
        f"{TOLERANCES.tolerance_rad * 1e3:g} mrad):"
    )
    print(
        f"  called predictable: {yes.sum()}, of which "
        f"{hit.mean() * 100 if yes.any() else float('nan'):.0f} % achieved <= 1.5x the accuracy"
    )
    print(
        f"  called unpredictable: {(~yes).sum()}, of which "
        f"{miss.mean() * 100 if (~yes).any() else float('nan'):.0f} % missed the accuracy"
    )
    ratio = achieved / predicted
    print(
        f"  achieved / predicted std: median {np.median(ratio):.2f}, 5-95 % "
        f"{np.percentile(ratio, 5):.2f}-{np.percentile(ratio, 95):.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("outliers", "markers", "scale", "verdict"))
    parser.add_argument(
        "--campaigns", type=int, default=20, help="verdict: random campaigns (default 20)"
    )
    args = parser.parse_args()
    for name, run in (
        ("outliers", outliers),
        ("markers", markers),
        ("scale", scale),
        ("verdict", lambda: verdict(args.campaigns)),
    ):
        if args.only in (None, name):
            run()


if __name__ == "__main__":
    main()
