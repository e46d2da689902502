"""Chen & Yang 1997, Examples 1 and 2, reproduced: prints how close we come to the paper's tables.

Run: python examples/paper_reproduction.py [paper_cases.json]
(default: the copy of the paper's numbers in tests/data/paper_cases.json; lengths in mm there)
"""

import json
import sys
from pathlib import Path

import numpy as np

from modcal_pin import (
    IdentifyOptions,
    MeasurementSet,
    Problem,
    apply_errors,
    error_layout,
    identify,
)
from modcal_pin.assembly.urdf_writer import chain_urdf
from modcal_pin.engine.error_geometry import ErrorParameters
from modcal_pin.robot.loading import from_urdf_text

source = (
    Path(sys.argv[1])
    if len(sys.argv) > 1
    else Path(__file__).parent.parent / "tests" / "data" / "paper_cases.json"
)
cases = json.loads(source.read_text())
COMPONENTS = ("dx", "dy", "dz", "rx", "ry", "rz")


def robot(case):
    """The paper's dyad chain as a URDF robot in metres, and its joint values in SI from the
    paper's."""
    P = np.array(case["T0_nominal"], dtype=float)
    P[:, :3, 3] *= 1e-3
    types = case["joint_types"]
    limits = [(-10.0, 10.0) if t == "R" else (-1.0, 1.0) if t == "P" else (0.0, 0.0) for t in types]
    model = from_urdf_text(chain_urdf(P, case["twists"], "paper", limits=limits), [f"link{len(P)}"])
    movable = [i for i, t in enumerate(types) if t in ("R", "P")]
    scale = np.array([1e-3 if t == "P" else 1.0 for t in types])
    return model, lambda q: (np.asarray(q, dtype=float) * scale)[..., movable]


def preset_truth(case, model):
    """The paper's "measured" robot: preset errors injected to first order in every dyad."""
    virtual = [
        f"joint{i}" for i, t in enumerate(case["joint_types"], start=1) if t not in ("R", "P")
    ]
    layout = error_layout(model, offsets=True, tool=False, fixed_joints=virtual)
    values = {}
    for i, (delta, dq) in enumerate(zip(case["preset_delta"], case["preset_dq"]), start=1):
        values.update(
            {f"joint{i}.{c}": v * (1e-3 if c[0] == "d" else 1.0) for c, v in zip(COMPONENTS, delta)}
        )
        if dq:
            values[f"joint{i}.dq"] = dq
    return apply_errors(model, ErrorParameters.from_dict(layout, values), mode="first_order")


def versus(T, printed):
    """Largest differences to a printed pose: rotation entries, position [mm]."""
    T, printed = np.array(T), np.array(printed, dtype=float)
    return np.abs(T[:3, :3] - printed[:3, :3]).max(), np.abs(T[:3, 3] * 1e3 - printed[:3, 3]).max()


for key in ("example1", "example2"):
    case = cases[key]
    model, si = robot(case)
    truth = preset_truth(case, model)
    q_table = si(case["q_table"])
    print(f"== {case['name']}")
    for label, m, printed in (("nominal", model, "nominal"), ("measured", truth, "measured")):
        rot, pos = versus(m.frame_placements(q_table)[0], case["paper"][printed])
        print(f"  {label:>22} pose vs paper: rotation {rot:.1e}, position {pos:.1e} mm")
    q = si(np.array(case["reproduced"]["calibration_poses"]))
    T = truth.frame_placements(q)
    data = MeasurementSet(model.joints, q, T[:, :3, 3], T[:, :3, :3])
    for offsets in (False, True):
        name = "7-parameter" if offsets else "6-parameter"
        result = identify(
            Problem(
                model,
                data,
                error_layout(model, offsets=offsets, tool=False),
                known_base=True,
                known_marker=True,
            ),
            IdentifyOptions.paper(),
        )
        steps = " -> ".join(f"{s:.2g}" for s in result.convergence.step_norms)
        print(
            f"  {name}: rank {result.statistics.n_identifiable} of {result.fit.n_parameters}, "
            f"{result.convergence.iterations} iterations, ||x|| {steps}"
        )
        printed = case["paper"].get(f"calibrated_{name[0]}param")
        if printed is not None:
            rot, pos = versus(result.fit.calibrated.frame_placements(q_table)[0], printed)
            print(f"  {'calibrated':>22} pose vs paper: rotation {rot:.1e}, position {pos:.1e} mm")
        rng = np.random.default_rng(1)
        test = np.column_stack(
            [
                rng.uniform(0, 0.2, 200) if kind == "prismatic" else rng.uniform(-np.pi, np.pi, 200)
                for kind in model.joint_kinds
            ]
        )
        before, after = (
            np.linalg.norm(
                m.frame_placements(test)[:, :3, 3] - truth.frame_placements(test)[:, :3, 3], axis=1
            ).mean()
            * 1e3
            for m in (model, result.fit.calibrated)
        )
        print(
            f"  {'':>22} mean error on 200 test poses {before:.3g} mm -> "
            f"{after:.2g} mm (x{before / after:.0f})"
        )
        if key == "example1" and not offsets:
            print("  unidentifiable:", "; ".join(c.text for c in result.fit.unidentifiable))
