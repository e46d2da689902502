"""A kit of Timor IMPROV module instances calibrated once, then predicting an arm never measured.

The kit: 7 instances of timor-python's IMPROV set (base B-1, the two-joint modules A-21, A-22,
A-23, the links L-4, L-5 and the hand E-12), assembled in the seven orders of ``kit/arm1.json``
.. ``kit/arm7.json`` (6R arms; serials per module index). For each campaign a true kit is drawn
(1 mm / 1 mrad on every connector and joint placement, 1 mrad joint offsets), arms 1-6 are
measured with 25 full poses of the tool connector each (0.05 mm / 0.1 mrad noise) in their own
random device frames, and the kit is calibrated from the first M of them. Arm 7, never measured,
is compiled from the kit; only its device frame is fitted, on 20 poses, and it is scored on 100
held-out poses against the same compiled from the true kit (the noise floor) and the nominal.

    python examples/timor/kit_campaign.py                 # M = 3 .. 6, campaigns of seeds 0 .. 4
    python examples/timor/kit_campaign.py --seeds 1 --unknown-marker

The same campaign through the commands is in docs/kit.md ("Timor module instances").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from modcal_pin import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.engine.error_model import ErrorLayout
from modcal_pin.engine.priors import Tolerances
from modcal_pin.kit.compile import compile_file_with_kit, predictability
from modcal_pin.kit.fit import KitProblem, calibrate_kit
from modcal_pin.kit.kit_file import Kit
from modcal_pin.kit.parameterisation import KitMeasurements
from modcal_pin.kit.simulate import Mounting, measure_mounting, random_timor_kit
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import exp6

ARMS = [Path(__file__).parent / "kit" / f"arm{k}.json" for k in range(1, 8)]
NOISE_M, NOISE_RAD = 5e-5, 1e-4
TOLERANCES = Tolerances(1e-3, 1e-3)


def measure(truth: Kit, arm: Path, mounting: Mounting, rng: np.random.Generator):
    """The arm's instances, and what the tracker records of it built from the true kit."""
    compiled, kit_assembly = compile_file_with_kit(arm, None, truth)
    model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
    return kit_assembly, measure_mounting(model, mounting, rng)


def mounting(poses: int, rng: np.random.Generator, marker: bool, device=None) -> Mounting:
    """A random device frame (1 m, any turn) and, with ``marker``, a marker within 5 cm."""
    if device is None:
        device = exp6(np.r_[rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi, 3)])
    offset = exp6(np.r_[rng.normal(0, 0.05, 3), rng.normal(0, 0.3, 3)]) if marker else np.eye(4)
    return Mounting(poses, NOISE_M, NOISE_RAD, device, offset)


def held_out_rms(kit: Kit, truth: Kit, rng: np.random.Generator, marker: bool) -> list[float]:
    """Arm 7's held-out position RMS [m] compiled from ``kit``, the truth and the nominal, each with
    only its registration fitted on 20 poses of one mounting."""
    fit_mounting = mounting(20, rng, marker)
    _, fit = measure(truth, ARMS[6], fit_mounting, rng)
    held = Mounting(100, NOISE_M, NOISE_RAD, fit_mounting.device, fit_mounting.marker)
    _, valid = measure(truth, ARMS[6], held, rng)
    out = []
    for source in (kit, truth, Kit()):
        compiled, _ = compile_file_with_kit(ARMS[6], None, source)
        model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
        options = IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD)
        problem = Problem(model, fit, ErrorLayout(()), known_marker=not marker)
        registration = identify(problem, options).registration.fitted
        out.append(evaluate(model, valid, "pose", registration).rms_position_m)
    return out


def campaign(seed: int, measured: int, marker: bool) -> dict:
    """One campaign: the true kit and arms 1-6 of ``seed``, the kit from the first ``measured``."""
    rng = np.random.default_rng(seed)
    _, first = compile_file_with_kit(ARMS[0], None, Kit())
    instances = dict(zip(first.assembly.serials, first.assembly.modules))
    truth = random_timor_kit(instances, rng)
    entries = [
        KitMeasurements(*measure(truth, arm, mounting(25, rng, marker), rng)) for arm in ARMS[:6]
    ]
    options = IdentifyOptions(tolerances=TOLERANCES)
    result = calibrate_kit(KitProblem(tuple(entries[:measured]), known_marker=not marker), options)
    _, target = compile_file_with_kit(ARMS[6], None, result.kit)
    verdict = predictability(result.kit, target, TOLERANCES, known_marker=not marker)
    kit_rms, floor, nominal = held_out_rms(result.kit, truth, rng, marker)
    return {
        "identifiable": result.n_identifiable,
        "parameters": result.layout.size,
        "predicted_std_m": verdict.std_m,
        "rms": kit_rms,
        "floor": floor,
        "nominal": nominal,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="campaigns (seeds 0 .. N-1)")
    parser.add_argument(
        "--unknown-marker", action="store_true", help="a marker at an unknown offset on the tool"
    )
    args = parser.parse_args()
    marker = args.unknown_marker
    print(
        f"IMPROV kit of 7 instances; arm 7 predicted from arms 1..M ({args.seeds} campaigns, "
        f"{'unknown marker' if marker else 'tool frame measured'})"
    )
    print(" M  identifiable  predicted std  arm 7 held-out  vs floor (worst)  vs nominal")
    for measured in range(3, 7):
        runs = [campaign(seed, measured, marker) for seed in range(args.seeds)]
        ratios = [r["rms"] / r["floor"] for r in runs]
        gains = [r["nominal"] / r["rms"] for r in runs]
        print(
            f"{measured:2d}  {runs[0]['identifiable']:4d} of {runs[0]['parameters']:3d}"
            f"  {np.median([r['predicted_std_m'] for r in runs]) * 1e3:9.4f} mm"
            f"  {np.median([r['rms'] for r in runs]) * 1e3:10.4f} mm"
            f"  {np.median(ratios):7.2f}x ({max(ratios):.2f}x)"
            f"  {np.median(gains):7.0f}x better"
        )
    print(f"noise floor (median): {np.median([r['floor'] for r in runs]) * 1e3:.4f} mm")


if __name__ == "__main__":
    main()
