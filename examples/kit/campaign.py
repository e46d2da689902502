"""A kit calibration campaign, rehearsed in simulation with the modcal commands.

The kit: 11 instances (3 Lr1 revolute modules R, 3 Lc1 cubes C, 3 Jr1 connectors J, 2 Jv1 fixed
connectors V), assembled as the chain R-J-C-V-R-J-C-V-R-J-C in the instance orders of
``order1.yaml`` .. ``order9.yaml``. A true kit is drawn (1 mm / 1 mrad on every socket and
connector, 1 mrad joint offsets); orders 1-8 are measured with 25 full poses each (0.05 mm /
0.1 mrad noise), each in its own device frame; the kit is calibrated from the first M of them; and
order 9, never measured, is compiled from the kit. Only its device frame is fitted, on 20 poses,
and it is scored on 100 held-out poses beside the truth (the noise floor) and the nominal kit.

    python examples/kit/campaign.py                    # M = 8, and the table for M = 3 .. 8
    python examples/kit/campaign.py --out /tmp/kit --measured 8 --no-table
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np

from modcal_pin import IdentifyOptions, Problem, evaluate, identify, read_csv
from modcal_pin.cli import main
from modcal_pin.engine.error_model import ErrorLayout
from modcal_pin.robot.loading import from_urdf_file

HERE = Path(__file__).parent
SERIALS = {
    "R": ["R-001", "R-002", "R-003"],
    "C": ["C-001", "C-002", "C-003"],
    "J": ["J-001", "J-002", "J-003"],
    "V": ["V-001", "V-002"],
}
TYPES = {"R": "Lr1", "C": "Lc1", "J": "Jr1", "V": "Jv1"}
TOOL = "c2_ee"
NOISE = ["--noise-mm", "0.05", "--noise-mrad", "0.1"]
# what the kit's maker states for every socket and connector: the prior of what the kit does not know
TOLERANCES = ["--tolerance-mm", "1", "--tolerance-mrad", "1"]


def chain_aim(name: str, order: dict) -> dict:
    """The keyed AIM of the chain R-J-C-V-R-J-C-V-R-J-C with the instances of ``order`` in place
    (how ``order*.yaml`` were written)."""
    modules, connections = {}, []
    for k in range(3):
        modules[f"r{k}"] = {"type": TYPES["R"], "serial": order["R"][k]}
        modules[f"c{k}"] = {"type": TYPES["C"], "serial": order["C"][k]}
        connections.append(
            {
                "name": f"j{k + 1}",
                "type": TYPES["J"],
                "serial": order["J"][k],
                "ports": {f"r{k}": "(z,x)", f"c{k}": "(-z,x)"},
            }
        )
        if k < 2:
            connections.append(
                {
                    "name": f"v{k + 1}",
                    "type": TYPES["V"],
                    "serial": order["V"][k],
                    "ports": {f"c{k}": "(y,z)", f"r{k + 1}": "(-z,x)"},
                }
            )
    return {"name": name, "modules": modules, "connections": connections}


def random_orders(count: int, rng: np.random.Generator) -> list[dict]:
    """``count`` different instance orders, the serials' own order first."""
    orders: list[dict] = []
    seen = set()
    while len(orders) < count:
        order = {
            kind: [str(s) for s in rng.permutation(serials)] if orders else list(serials)
            for kind, serials in SERIALS.items()
        }
        key = tuple(itertools.chain.from_iterable(order.values()))
        if key not in seen:
            seen.add(key)
            orders.append(order)
    return orders


def modcal(*argv) -> None:
    code = main([str(a) for a in argv])
    if code:
        raise SystemExit(f"modcal {' '.join(map(str, argv))} failed ({code})")


def simulate_campaign(out: Path, seed: int = 0) -> None:
    """The true kit and the measurements of orders 1-8 (25 poses) and 9 (20 + 100 held-out)."""
    rng = np.random.default_rng(seed)
    aims = [HERE / f"order{k}.yaml" for k in range(1, 10)]
    modcal("simulate-kit", *aims, "--seed", seed, "-o", out / "truth_kit.yaml")
    for k, aim in enumerate(aims, start=1):
        device = ",".join(
            f"{v:.6f}" for v in np.r_[rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi, 3)]
        )
        extra = (
            [
                "--validation-poses",
                100,
                "--validation-out",
                out / "order9_valid.csv",
                "--truth-out",
                out / "order9_truth.urdf",
            ]
            if k == 9
            else []
        )
        modcal(
            "simulate",
            aim,
            "--kit",
            out / "truth_kit.yaml",
            "--tool",
            TOOL,
            "--poses",
            20 if k == 9 else 25,
            "--seed",
            seed + k,
            f"--device-frame={device}",
            *NOISE,
            "-o",
            out / f"order{k}.csv",
            *extra,
        )


def held_out(urdf: Path, out: Path):
    """RMS errors on order 9's 100 held-out poses after fitting only its device frame on its 20 poses."""
    model = from_urdf_file(urdf, [TOOL])
    fit = identify(
        Problem(model, read_csv(out / "order9.csv"), ErrorLayout(()), known_marker=True),
        IdentifyOptions(noise_m=5e-5, noise_rad=1e-4),
    )
    return evaluate(model, read_csv(out / "order9_valid.csv"), "pose", fit.registration.fitted)


def calibrate(out: Path, measured: int) -> dict:
    """Calibrate the kit from orders 1..``measured`` and predict order 9; the figures."""
    assemblies = [
        a
        for k in range(1, measured + 1)
        for a in ("--assembly", HERE / f"order{k}.yaml", out / f"order{k}.csv")
    ]
    modcal(
        "calibrate-kit",
        *assemblies,
        "--known-marker",
        *NOISE,
        *TOLERANCES,
        "-o",
        out / f"kit{measured}.yaml",
    )
    modcal(
        "aim2urdf",
        HERE / "order9.yaml",
        *TOLERANCES,
        "--kit",
        out / f"kit{measured}.yaml",
        "-o",
        out / f"order9_kit{measured}.urdf",
    )
    return {"kit": held_out(out / f"order9_kit{measured}.urdf", out)}


def main_campaign() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", default="kit_campaign", help="folder for the files (default ./kit_campaign)"
    )
    parser.add_argument(
        "--measured", type=int, default=8, help="measured orders the kit is calibrated from"
    )
    parser.add_argument(
        "--no-table", action="store_true", help="skip the table for 3 .. 8 measured orders"
    )
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    simulate_campaign(out)
    modcal("aim2urdf", HERE / "order9.yaml", "-o", out / "order9_nominal.urdf")
    floor, nominal = (
        held_out(out / "order9_truth.urdf", out),
        held_out(out / "order9_nominal.urdf", out),
    )
    sizes = [args.measured] if args.no_table else sorted({*range(3, 9), args.measured})
    print(
        "\norder 9 (never measured), held-out RMS over 100 poses with its device frame fitted on 20:"
    )
    print(
        f"  truth (noise floor) {floor.rms_position_m * 1e3:.4f} mm {floor.rms_orientation_rad * 1e3:.4f} mrad"
    )
    print(
        f"  nominal kit         {nominal.rms_position_m * 1e3:.4f} mm {nominal.rms_orientation_rad * 1e3:.4f} mrad"
    )
    for measured in sizes:
        kit = calibrate(out, measured)["kit"]
        print(
            f"  kit from {measured} orders  {kit.rms_position_m * 1e3:.4f} mm {kit.rms_orientation_rad * 1e3:.4f} "
            f"mrad ({kit.rms_position_m / floor.rms_position_m:.2f}x the floor, "
            f"{nominal.rms_position_m / kit.rms_position_m:.1f}x better than nominal)"
        )


if __name__ == "__main__":
    main_campaign()
