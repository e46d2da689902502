"""Pose selection judged by the model error: selected sets against random ones (and FIGAROH's DETMAX
D-optimal choice), with the predicted accuracy beside the achieved one. Prints tables; asserts
nothing.

For each case (robot, measured frame, measure, K) and seed: 2,000 candidate configurations are drawn
within the joint limits and a true robot with 1 mm / 1 mrad placement errors and 1 mrad joint
offsets. Each method picks K candidates; the true robot is measured there (0.05 mm / 0.1 mrad noise)
and calibrated (6-parameter model, the default; base and marker known, as for simulated data). The
**model error** is the RMS position error of the calibrated robot's measured frame against the truth
over 1,000 random configurations (no noise); the held-out RMS is that of 100 noisy measurements
there. "random" is K candidates drawn at random. Every method of a seed gets the same truth and the
same noise draws, so that the comparison is not buried in the noise.

    python benchmarks/bench_pose_selection.py                     # all cases, 10 seeds: about 5
    minutes python benchmarks/bench_pose_selection.py --seeds 3 --cases ur10-position python
    benchmarks/bench_pose_selection.py --figaroh           # adds FIGAROH's DETMAX choice (the bench
    extra)
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from modcal_pin import (
    IdentifyOptions,
    Problem,
    apply_errors,
    error_layout,
    evaluate,
    identify,
    load_model,
    random_configurations,
    random_errors,
    simulate_measurements,
)
from modcal_pin.planning.design import Experiment, ExperimentDesign
from modcal_pin.planning.plans import PlanOptions, plan_poses
from modcal_pin.planning.pose_selection import SELECTION_CRITERIA, Selector

NOISE_M, NOISE_RAD = 5e-5, 1e-4
CASES = {
    "ur10-position": ("ur10", "tool0", "position", 15),
    "ur10-pose": ("ur10", "tool0", "pose", 15),
    "panda-position": ("panda", "panda_hand", "position", 20),
    "panda-pose": ("panda", "panda_hand", "pose", 20),
}


def figaroh_detmax(G: np.ndarray, k: int, seed: int) -> np.ndarray:
    """FIGAROH 1.0.2's DETMAX exchange (``figaroh.optimal.base_optimal_calibration.Detmax``: a
    random start, then add-the-best / remove-the-least until they agree) on the candidates'
    information matrices ``G_i^T G_i``. Two things are changed, not its algorithm: the criterion
    det(M)^(1/n) is evaluated with numpy instead of picos (the same value, 100x faster), and the
    final set is recorded (1.0.2 keeps it in a local variable only)."""
    import random

    from figaroh.optimal.base_optimal_calibration import Detmax

    class NumpyDetmax(Detmax):
        def get_critD(self, chosen):
            M = sum(self.pool[i] for i in chosen)
            sign, logdet = np.linalg.slogdet(M)
            self.last = list(chosen)
            return float(np.exp(logdet / M.shape[0])) if sign > 0 else 0.0

    random.seed(seed)
    detmax = NumpyDetmax({i: g.T @ g for i, g in enumerate(G)}, k)
    detmax.main_algo()
    return np.array(detmax.last)


def run_case(
    name: str, seeds: int, methods: list[str], with_figaroh: bool, n_candidates: int
) -> None:
    robot, tool, measure, k = CASES[name]
    model = load_model(robot, [tool])
    layout = error_layout(model, offsets=False, tool=True)  # the calibrate default: --model 6
    options = IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD)
    names = ["random", *methods] + (["figaroh"] if with_figaroh else [])
    rows: dict[str, list] = {m: [] for m in names}
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        candidates = random_configurations(model, n_candidates, rng)
        truth = apply_errors(model, random_errors(layout, rng, 1e-3, 1e-3, 1e-3))
        test = random_configurations(model, 1000, rng)
        planning = random_configurations(
            model, 1000, rng
        )  # where the selection expects the robot to work
        design = ExperimentDesign(
            model,
            layout,
            candidates,
            Experiment(
                measure=measure,
                noise_m=NOISE_M,
                noise_rad=NOISE_RAD,
                known_base=True,
                known_marker=True,
            ),
        )
        G, W = design.rows(candidates), design.prediction_weights(planning)
        for method in names:
            started = time.perf_counter()
            if method == "random":
                chosen = rng.choice(len(candidates), k, replace=False)
            elif method == "figaroh":
                chosen = figaroh_detmax(G, k, seed)
            else:
                chosen = Selector(G, design.n_registration, method, W[0]).select(k).chosen
            elapsed = time.perf_counter() - started
            noise = np.random.default_rng(
                [seed, 1]
            )  # the same noise draws for every method (common numbers)
            data = simulate_measurements(
                truth, candidates[chosen], noise, measure, NOISE_M, NOISE_RAD
            )
            result = identify(
                Problem(model, data, layout, known_base=True, known_marker=True), options
            )
            error = (
                result.fit.calibrated.frame_placements(test)[:, :3, 3]
                - truth.frame_placements(test)[:, :3, 3]
            )
            held_out = simulate_measurements(truth, test[:100], noise, measure, NOISE_M, NOISE_RAD)
            predicted = design.predicted_accuracy(G[chosen], W)
            rows[method].append(
                (
                    float(np.sqrt(np.mean(np.sum(error**2, axis=1)))),
                    evaluate(result.fit.calibrated, held_out, measure).rms_position_m,
                    predicted.model_rms_position_m or np.nan,
                    predicted.heldout_rms_position_m or np.nan,
                    design.observability(G[chosen]),
                    elapsed,
                )
            )
    _print_case(name, k, n_candidates, rows)


def _print_case(name: str, k: int, n_candidates: int, rows: dict) -> None:
    base = np.mean([r[0] for r in rows["random"]])
    print(
        f"\n{name}, K = {k}, {n_candidates} candidates, {len(rows['random'])} seeds "
        "(means; model error = calibrated FK vs truth)"
    )
    print(
        f"{'method':>8} {'model mm':>9} {'vs random':>9} {'pred mm':>8} {'ach/pred':>8} "
        f"{'held mm':>8} {'held/pred':>9} {'time s':>7}  O1        O2        "
        "O3        O4        O5        D"
    )
    for method, values in rows.items():
        model, held, pmodel, pheld = (np.array([v[i] for v in values]) for i in range(4))
        obs = [v[4] for v in values]
        o = [np.mean([getattr(x, c) for x in obs]) for c in ("O1", "O2", "O3", "O4", "O5", "D")]
        print(
            f"{method:>8} {model.mean() * 1e3:9.4f} {model.mean() / base:9.3f} "
            f"{np.nanmean(pmodel) * 1e3:8.4f} {model.mean() / np.nanmean(pmodel):8.3f} "
            f"{held.mean() * 1e3:8.4f} {held.mean() / np.nanmean(pheld):9.3f} "
            f"{np.mean([v[5] for v in values]):7.3f}  " + "  ".join(f"{x:8.3g}" for x in o)
        )


def speed(repeats: int = 3) -> None:
    """Choosing K = 30 of 5,000 candidates on the 7-DoF Panda (full poses, registration estimated):
    candidates, design, selection and the comparison with random sets, as select-poses runs them."""
    model = load_model("panda", ["panda_hand"])
    layout = error_layout(model, tool=False)
    times = []
    for seed in range(repeats):
        started = time.perf_counter()
        plan = plan_poses(
            model,
            layout,
            30,
            np.random.default_rng(seed),
            options=PlanOptions(n_candidates=5000, table=()),
        )
        times.append(time.perf_counter() - started)
    print(
        f"\nspeed: Panda, K = 30 of 5,000 candidates, criterion I: {statistics.median(times):.2f} "
        f"s (median of {repeats}; selection alone {plan.time_s:.2f} s, "
        f"{plan.selection.passes} passes)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument(
        "--cases", default=",".join(CASES), help=f"comma-separated, of {list(CASES)}"
    )
    parser.add_argument(
        "--criteria", default="D,I", help=f"comma-separated, of {SELECTION_CRITERIA}"
    )
    parser.add_argument("--candidates", type=int, default=2000)
    parser.add_argument(
        "--figaroh", action="store_true", help="also FIGAROH 1.0.2's DETMAX D-optimal choice"
    )
    args = parser.parse_args()
    for name in args.cases.split(","):
        run_case(name, args.seeds, args.criteria.split(","), args.figaroh, args.candidates)
    speed()


if __name__ == "__main__":
    main()
