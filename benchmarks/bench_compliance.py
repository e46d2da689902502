"""Joint compliance (elasto-geometric calibration, issue 17) on simulated robots: what a geometric
model misses when the arm bends under gravity, and what the compliance blocks recover. Prints a
table per figure and one JSON line per figure; asserts nothing.

The truth is the example-robot-data robot with random placement errors (1 mm / 1 mrad, 1 mrad
joint offsets) whose compliant joints bend by ``dq_i = -c_i tau_i(q)``, c drawn uniformly in
2-8e-6 rad/(N m), tau the gravity torques of the truth (its URDF inertias, and the payload of
each row). The tracker measures the bent robot's tool pose (0.05 mm / 0.1 mrad noise); the data
keep the commanded (encoder) readings. Every fit has ``known_base`` and ``known_marker`` (the
device frame and the tool point are the robot's). Held-out rows are scored against the noise
floor, the true robot at the true bent joint values of the same rows.

    python benchmarks/bench_compliance.py                 # every figure, 5 seeds, about 1 minute
    python benchmarks/bench_compliance.py --only payload  # one of: static, payload, inertia,
                                                          # timing, vertical
    python benchmarks/bench_compliance.py --seeds 10
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from modcal_pin import (
    CalibrationResult,
    IdentifyOptions,
    JointCompliances,
    KinematicModel,
    MeasurementSet,
    Payload,
    Problem,
    apply_errors,
    compliance_blocks,
    error_layout,
    evaluate,
    identify,
    load_model,
    random_configurations,
    random_errors,
    simulate_measurements,
)

NOISE_M, NOISE_RAD = 5e-5, 1e-4
OPTIONS = IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD)
UR10 = ("ur10", "tool0", ("shoulder_lift_joint", "elbow_joint", "wrist_1_joint"))
PANDA = ("panda", "panda_hand_tcp", ("panda_joint2", "panda_joint4", "panda_joint6"))
COM_M = (0.0, 0.0, 0.1)  # the payload's centre of mass in the tool frame [m]
COMPLIANCE_RANGE = (2e-6, 8e-6)  # rad/(N m)


@dataclass(frozen=True)
class Scenario:
    """A simulated experiment: the robot (example-robot-data name, measured frame, compliant
    joints), the numbers of fitted and held-out poses, the payload masses [kg] the fitted rows are
    split over (in equal parts) and the held-out rows' mass, and ``inertia_scale``: the factor on
    each link's mass and rotational inertia of the truth, whose torques bend it (the fit always
    uses the nominal inertias)."""

    robot: tuple[str, str, tuple[str, ...]] = UR10
    n_fit: int = 100
    n_held: int = 100
    fit_kg: tuple[float, ...] = (0.0,)
    held_kg: float = 0.0
    inertia_scale: Callable[[np.random.Generator, int], np.ndarray] | None = None


@dataclass(frozen=True)
class Simulated:
    """One draw of a scenario: the nominal model, the true compliances, the fitted and held-out
    data (commanded readings, each row's payload mass) and the held-out noise floor [m]."""

    model: KinematicModel
    compliances: dict
    fit: MeasurementSet
    held: MeasurementSet
    floor_m: float


def scaled_inertias(model: KinematicModel, scale: np.ndarray) -> KinematicModel:
    """``model`` with link i's mass and rotational inertia times ``scale[i]`` (same centres of
    mass), so its gravity torques are those of a robot whose inertias are that far off."""
    robot = model.pinocchio_model()
    for i, factor in enumerate(scale):
        inertia = robot.inertias[i]
        robot.inertias[i] = pin.Inertia(
            factor * inertia.mass, inertia.lever, factor * inertia.inertia
        )
    return model.with_pinocchio_model(robot, model.rigid)


def simulate(scenario: Scenario, seed: int) -> Simulated:
    """The scenario drawn with ``seed``: true geometry and compliances, poses, bent measurements."""
    name, frame, joints = scenario.robot
    model = load_model(name, [frame])
    rng = np.random.default_rng(seed)
    errors = random_errors(error_layout(model, offsets=True), rng, 1e-3, 1e-3, 1e-3)
    truth = apply_errors(model, errors)
    compliances = dict(zip(joints, rng.uniform(*COMPLIANCE_RANGE, len(joints))))
    loaded = truth
    if scenario.inertia_scale is not None:
        n_links = len(truth.pinocchio_model().inertias)
        loaded = scaled_inertias(truth, scenario.inertia_scale(rng, n_links))
    n = scenario.n_fit + scenario.n_held
    values = random_configurations(model, n, rng)
    split = np.arange(scenario.n_fit) * len(scenario.fit_kg) // scenario.n_fit
    kg = np.r_[np.asarray(scenario.fit_kg)[split], np.full(scenario.n_held, scenario.held_kg)]
    bent = JointCompliances(compliances, frame).deflected(loaded, values, Payload(0.0, COM_M), kg)
    measured = simulate_measurements(truth, bent, rng, "pose", NOISE_M, NOISE_RAD)
    data = replace(measured.with_joint_values(model.joints, values), payload_kg=kg)
    fit, held = data.subset(np.arange(scenario.n_fit)), data.subset(np.arange(scenario.n_fit, n))
    true_held = held.with_joint_values(model.joints, bent[scenario.n_fit :])
    floor = evaluate(truth, true_held, "pose").rms_position_m
    return Simulated(model, compliances, fit, held, floor)


def calibrate(sim: Simulated, compliant: tuple[str, ...]) -> CalibrationResult:
    """The fit of ``sim.fit`` with compliance on ``compliant`` (none: geometric only)."""
    layout = error_layout(sim.model)
    if compliant:
        layout = compliance_blocks(layout, compliant)
    problem = Problem(
        sim.model, sim.fit, layout, known_base=True, known_marker=True, payload=Payload(0.0, COM_M)
    )
    return identify(problem, OPTIONS)


def held_out_x_floor(result: CalibrationResult, sim: Simulated) -> float:
    """Held-out RMS position error of the fit (bent by its compliances) over the noise floor."""
    stats = evaluate(
        result.fit.calibrated, result.fit.bent(sim.held), "pose", result.registration.fitted
    )
    return stats.rms_position_m / sim.floor_m


def compliance_z(result: CalibrationResult, sim: Simulated) -> dict[str, float]:
    """Per true compliance: |estimate - truth| / std (inf when not identified)."""
    layout, out = result.fit.layout, {}
    for joint, true in sim.compliances.items():
        i = layout.index(f"{joint}.c")
        if not result.fit.identifiable[i]:
            out[joint] = float("inf")
            continue
        out[joint] = abs(result.fit.parameters.values[i] - true) / result.fit.std[i]
    return out


def relative_std(result: CalibrationResult, sim: Simulated) -> dict[str, float]:
    """Per true compliance: its std / truth (how well the data determine it)."""
    i = {j: result.fit.layout.index(f"{j}.c") for j in sim.compliances}
    return {j: result.fit.std[i[j]] / c for j, c in sim.compliances.items()}


def compliance_ratio(result: CalibrationResult, sim: Simulated) -> dict[str, float]:
    """Per true compliance: estimate / truth."""
    i = {j: result.fit.layout.index(f"{j}.c") for j in sim.compliances}
    return {j: result.fit.parameters.values[i[j]] / c for j, c in sim.compliances.items()}


def figure(name: str, target: str | None, values: list[float]) -> dict:
    """A figure over seeds: mean, min and max, and against ``target`` (">= x", "<= x" or None,
    a figure that is only reported) the worst seed and whether it meets it."""
    out = {
        "figure": name,
        "target": target,
        "mean": round(float(np.mean(values)), 4),
        "min": round(float(np.min(values)), 4),
        "max": round(float(np.max(values)), 4),
        "per_seed": [round(float(v), 4) for v in values],
    }
    if target is not None:
        sign, bound = target.split()
        worst = min(values) if sign == ">=" else max(values)
        out["worst"] = round(float(worst), 4)
        out["meets_target"] = bool(worst >= float(bound) if sign == ">=" else worst <= float(bound))
    return out


def report(title: str, figures: list[dict]) -> None:
    """The table of ``figures``, then one JSON line per figure."""
    print(f"\n{title}")
    print(f"{'figure':<60} {'target':>8} {'mean':>10} {'min':>10} {'max':>10}  met")
    for f in figures:
        met = {True: "yes", False: "NO", None: "-"}[f.get("meets_target")]
        print(
            f"{f['figure']:<60} {f['target'] or '-':>8} {f['mean']:>10.4g} {f['min']:>10.4g} "
            f"{f['max']:>10.4g}  {met}"
        )
    for f in figures:
        print(json.dumps(f), flush=True)


def static(seeds: int) -> None:
    """UR10 at no payload: geometric-only vs compliant fit, and the compliances' z-scores."""
    joints = UR10[2]
    geometric, compliant = [], []
    z, spread = {j: [] for j in joints}, {j: [] for j in joints}
    for seed in range(seeds):
        sim = simulate(Scenario(), seed)
        geometric.append(held_out_x_floor(calibrate(sim, ()), sim))
        result = calibrate(sim, joints)
        compliant.append(held_out_x_floor(result, sim))
        for joint, value in compliance_z(result, sim).items():
            z[joint].append(value)
            spread[joint].append(relative_std(result, sim)[joint])
    report(
        f"UR10, 100 + 100 full poses, no payload, {seeds} seeds: held-out RMS position / floor",
        [
            figure("static: geometric-only held-out / floor", ">= 1.5", geometric),
            figure("static: compliant held-out / floor", "<= 1.1", compliant),
            *(figure(f"static: |c - truth| / std, {j}", "<= 3", z[j]) for j in joints),
            *(figure(f"static: std / truth, {j}", None, spread[j]) for j in joints),
        ],
    )


def payload(seeds: int) -> None:
    """Fit at 0 and 5 kg (half each), predict held-out rows at 10 kg."""
    joints = UR10[2]
    mixed = Scenario(fit_kg=(0.0, 5.0), held_kg=10.0)
    single = Scenario(fit_kg=(0.0,), held_kg=10.0)
    out = {"two": [], "one": [], "geometric": [], "z": {j: [] for j in joints}}
    for seed in range(seeds):
        sim = simulate(mixed, seed)
        result = calibrate(sim, joints)
        out["two"].append(held_out_x_floor(result, sim))
        out["geometric"].append(held_out_x_floor(calibrate(sim, ()), sim))
        for joint, value in compliance_z(result, sim).items():
            out["z"][joint].append(value)
        sim = simulate(single, seed)
        out["one"].append(held_out_x_floor(calibrate(sim, joints), sim))
    report(
        f"UR10 payload transfer (com {COM_M} m in tool0), {seeds} seeds: held-out at 10 kg / floor",
        [
            figure("payload: fit at 0 + 5 kg, compliant, held-out / floor", "<= 1.2", out["two"]),
            figure(
                "payload: fit at 0 + 5 kg, geometric, held-out / floor", ">= 1.5", out["geometric"]
            ),
            figure("payload: fit at 0 kg only, compliant, held-out / floor", "<= 1.2", out["one"]),
            *(figure(f"payload: |c - truth| / std, {j}", "<= 3", out["z"][j]) for j in joints),
        ],
    )


def _uniform(factor: float) -> Callable[[np.random.Generator, int], np.ndarray]:
    return lambda rng, n: np.full(n, factor)


def _per_link(spread: float) -> Callable[[np.random.Generator, int], np.ndarray]:
    return lambda rng, n: 1.0 + rng.choice([-spread, spread], n)


def inertia(seeds: int) -> None:
    """The truth bends under 10 % more (or per link +-10 %) inertia than the fit's nominal."""
    joints = UR10[2]
    cases = {
        "all links x1.1, no payload": Scenario(inertia_scale=_uniform(1.1)),
        "all links x1.1, fit 0 + 5 kg, held 10 kg": Scenario(
            fit_kg=(0.0, 5.0), held_kg=10.0, inertia_scale=_uniform(1.1)
        ),
        "each link x0.9 or x1.1, no payload": Scenario(inertia_scale=_per_link(0.1)),
    }
    figures = []
    for label, scenario in cases.items():
        held, ratio = [], {j: [] for j in joints}
        for seed in range(seeds):
            sim = simulate(scenario, seed)
            result = calibrate(sim, joints)
            held.append(held_out_x_floor(result, sim))
            for joint, value in compliance_ratio(result, sim).items():
                ratio[joint].append(value)
        figures.append(figure(f"inertia ({label}): held-out / floor", None, held))
        figures += [figure(f"inertia ({label}): c / truth, {j}", None, ratio[j]) for j in joints]
    report(f"UR10, inertias of the truth off from the nominal the fit uses, {seeds} seeds", figures)


def best_times(sim: Simulated, compliant: tuple[str, ...], repeats: int = 3) -> tuple[float, float]:
    """The best identification times [s] of ``repeats`` runs without and with compliance on
    ``compliant``, taken in turn (a burst of load on the machine touches both)."""
    without, with_c = [], []
    for _ in range(repeats):
        without.append(calibrate(sim, ()).convergence.time_s)
        with_c.append(calibrate(sim, compliant).convergence.time_s)
    return min(without), min(with_c)


def timing(seeds: int) -> None:
    """Identification time with compliance over without (best of 3 each), UR10 and Panda; half
    the rows carry a 5 kg payload (its torques are a second gravity pass)."""
    del seeds  # one data set per robot: the timing, not the draw, is measured
    figures, rows = [], []
    for robot, n in ((UR10, 100), (PANDA, 10_000)):
        sim = simulate(Scenario(robot=robot, n_fit=n, n_held=10, fit_kg=(0.0, 5.0)), 0)
        without, with_c = best_times(sim, robot[2])
        rows.append((robot[0], n, without, with_c))
        figures.append(
            figure(f"timing: {robot[0]} {n} poses, with / without", "<= 2", [with_c / without])
        )
    print("\nidentification time, best of 3 [s]")
    for name, n, without, with_c in rows:
        print(f"  {name} {n} full poses: without {without:.4f}, with compliance {with_c:.4f}")
    report("identification time with compliance / without", figures)


def vertical(seeds: int) -> None:
    """A compliance on the UR10's vertical first axis (no gravity torque): not identifiable."""
    joints = ("shoulder_pan_joint", *UR10[2])
    flagged, reported = [], []
    for seed in range(seeds):
        sim = simulate(Scenario(), seed)
        result = calibrate(sim, joints)
        i = result.fit.layout.index("shoulder_pan_joint.c")
        flagged.append(float(not result.fit.identifiable[i]))
        reported.append(float("shoulder_pan_joint" in result.fit.compliances.values))
        print(
            f"  seed {seed}: shoulder_pan_joint.c = {result.fit.parameters.values[i]:.4g} "
            f"+- {result.fit.std[i]:.3g} rad/(N m), identifiable {bool(result.fit.identifiable[i])}"
        )
    report(
        f"UR10 compliance on the vertical shoulder_pan_joint, {seeds} seeds",
        [
            figure("vertical: reported unidentifiable (1 = yes)", ">= 1", flagged),
            figure("vertical: in fit.compliances (1 = yes)", "<= 0", reported),
        ],
    )


FIGURES = {
    "static": static,
    "payload": payload,
    "inertia": inertia,
    "timing": timing,
    "vertical": vertical,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", choices=list(FIGURES), help="one figure only")
    parser.add_argument("--seeds", type=int, default=5, help="seeds per figure (default 5)")
    args = parser.parse_args()
    if args.seeds < 1:
        parser.error("--seeds must be 1 or more")
    for name, run in FIGURES.items():
        if args.only in (None, name):
            run(args.seeds)


if __name__ == "__main__":
    main()
