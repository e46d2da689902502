"""modcal_pin's compiled Timor assemblies against Timor's own models: joints, tool frame and FK.

Timor (timor-python 1.1.1) needs Pinocchio 2 (``pin<3``), so it cannot share modcal_pin's
environment; give a Python that has it (``--timor-python``), e.g.::

    python3 -m venv /tmp/timor-ref && /tmp/timor-ref/bin/pip install timor-python
    .venv/bin/python benchmarks/bench_vs_timor.py --timor-python /tmp/timor-ref/bin/python

``import timor`` fetches JSON schemas and a list of extra module sets over the network; the
reference run works offline by giving Timor empty local schemas (through its own configuration
file, in a temporary HOME) and failing the module-set listing (which Timor then skips).

For each shipped set (IMPROV, geometric_primitive_modules) the script builds random serial
assemblies (a base, random modules that mate the free connector before them, an end effector),
writes them in Timor's JSON form, lets Timor build each (``ModuleAssembly.from_json_data``) and
evaluate its TCP at 20 random configurations, and compiles the same file with modcal_pin
(``aim_to_urdf``). It prints, per set, whether the joint names and order and the tool frame are
the same and the worst pose difference at the tool frame, also for the two arms of
``examples/timor`` (an IMPROV 6R arm, a 4R+1P arm of primitives); and the time to read a set and
compile a 7-module assembly.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from modcal_pin.assembly.compiler import aim_to_urdf
from modcal_pin.assembly.timor_compiler import UNLIMITED
from modcal_pin.assembly.timor_files import sample_set
from modcal_pin.assembly.timor_set import ModuleSet, load_module_set

EXAMPLES = Path(__file__).parent.parent / "examples" / "timor"

REFERENCE = r"""
import importlib, json, os, pathlib, sys
home = pathlib.Path(os.environ["HOME"])
schemas = home / "schemata"
schemas.mkdir(exist_ok=True)
for name in ("PoseSchema", "TaskSchema", "ModuleSchema", "SolutionSchema"):
    (schemas / f"{name}.json").write_text(json.dumps(
        {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": f"urn:{name}"}))
(home / ".config").mkdir(exist_ok=True)
(home / ".config" / "timor.config").write_text(f"[FILE_LOCATIONS]\nschema_dir = {schemas}\n")
cobra = importlib.import_module("cobra.robot.robot")
def offline(*args, **kwargs):
    raise TimeoutError("offline")
cobra.get_available_module_dbs = offline
import numpy as np
from timor import ModuleAssembly, ModulesDB
results = []
for path, seed in json.loads(sys.argv[1]):
    data = json.load(open(path))
    robot = ModuleAssembly.from_json_data(data, ModulesDB.from_name(data["moduleSet"])).robot
    model = robot.model
    rng = np.random.default_rng(seed)
    qs = [rng.uniform(model.lowerPositionLimit, model.upperPositionLimit) for _ in range(20)]
    results.append({"joints": [model.names[i] for i in range(1, model.njoints)],
                    "tcp": model.frames[robot.tcp].name, "q": [q.tolist() for q in qs],
                    "fk": [robot.fk(q).homogeneous.tolist() for q in qs],
                    "inertias": [model.inertias[i].toDynamicParameters().tolist()
                                 for i in range(model.njoints)],
                    "limits": [model.lowerPositionLimit.tolist(), model.upperPositionLimit.tolist(),
                               model.effortLimit.tolist(), model.velocityLimit.tolist()]})
print(json.dumps(results))
"""


def random_chain(module_set: ModuleSet, length: int, rng: np.random.Generator) -> dict:
    """A serial assembly in Timor's JSON form: a base, random modules, an end effector."""
    modules = list(module_set.modules.values())
    ports = {m.id: [c for b in m.bodies for c in b.connectors] for m in modules}
    bases = [m for m in modules if any(c.type == "base" for c in ports[m.id])]
    order = [bases[int(rng.integers(len(bases)))]]
    base = next(c for c in ports[order[0].id] if c.type == "base")
    free = next(c for c in ports[order[0].id] if c is not base)
    connections = []
    for k in range(1, length):
        last = k == length - 1
        fits = [
            (m, c)
            for m in modules
            for c in ports[m.id]
            if not c.mismatches(free)
            and len(ports[m.id]) == 2
            and any(o.type == "eef" for o in ports[m.id] if o is not c) == last
        ]
        module, mate = fits[int(rng.integers(len(fits)))]
        connections.append([k - 1, free.id, k, mate.id])
        order.append(module)
        free = next(c for c in ports[module.id] if c is not mate)
    return {
        "moduleSet": module_set.name,
        "moduleOrder": [m.id for m in order],
        "moduleConnection": connections,
        "baseConnection": [[0, base.id, 0]],
        "basePose": [_random_pose(rng).tolist()],
    }


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    return pin.exp6(pin.Motion(rng.normal(size=6) * [0.3, 0.3, 0.3, 1, 1, 1])).homogeneous


def compare(path: Path, reference: dict) -> tuple[bool, bool, float, float, float, float]:
    """Same joints (names, order), same tool frame, worst tool-frame error [m], [rad], and the
    largest difference of the moving joints' inertias (mass, first and second moments: the
    bodies they carry) and of the position and effort limits (Timor's infinite ones are our
    ``UNLIMITED``)."""
    compiled = aim_to_urdf(path)
    model = pin.buildModelFromXML(compiled.urdf)
    data = model.createData()
    tool = model.getFrameId(compiled.tool_frame)
    worst_m = worst_rad = 0.0
    for q, T in zip(reference["q"], reference["fk"]):
        pin.framesForwardKinematics(model, data, np.array(q))
        error = pin.log6(pin.SE3(np.array(T)).inverse() * data.oMf[tool]).vector
        worst_m = max(worst_m, float(np.linalg.norm(error[:3])))
        worst_rad = max(worst_rad, float(np.linalg.norm(error[3:])))
    joints = [model.names[i] for i in range(1, model.njoints)]
    ours = [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
    theirs = np.array(reference["inertias"][1:]).reshape(-1, 10)
    inertia = float(np.max(np.abs(np.array(ours).reshape(-1, 10) - theirs), initial=0.0))
    limits = [model.lowerPositionLimit, model.upperPositionLimit, model.effortLimit]
    theirs = np.array(reference["limits"][:3])
    theirs = np.where(np.isinf(theirs), np.copysign(UNLIMITED, theirs), theirs)
    limit = float(np.max(np.abs(np.array(limits) - theirs), initial=0.0))
    same = joints == reference["joints"], compiled.tool_frame == reference["tcp"]
    return *same, worst_m, worst_rad, inertia, limit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--timor-python", required=True, help="a Python with timor-python")
    parser.add_argument("--assemblies", type=int, default=10, help="per set (default 10)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as folder:
        jobs = []
        for name in ("IMPROV", "geometric_primitive_modules"):
            module_set = load_module_set(sample_set(name))
            for k in range(args.assemblies):
                path = Path(folder) / f"{name}_{k}.json"
                path.write_text(json.dumps(random_chain(module_set, int(rng.integers(3, 9)), rng)))
                jobs.append((name, str(path), k))
        for example in ("improv_arm.json", "primitive_arm.json"):
            jobs.append((example, str(EXAMPLES / example), 0))
        env = dict(os.environ, HOME=folder)
        done = subprocess.run(
            [args.timor_python, "-c", REFERENCE, json.dumps([[p, k] for _, p, k in jobs])],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        )
        references = json.loads(done.stdout.strip().splitlines()[-1])
        print(
            f"{'set':30s} {'assemblies':>10s} {'joints same':>12s} {'tool same':>10s} "
            f"{'worst m':>10s} {'worst rad':>10s} {'inertias':>9s} {'limits':>7s}"
        )
        for name in (
            "IMPROV",
            "geometric_primitive_modules",
            "improv_arm.json",
            "primitive_arm.json",
        ):
            rows = [compare(Path(p), r) for (n, p, _), r in zip(jobs, references) if n == name]
            print(
                f"{name:30s} {len(rows):10d} {sum(r[0] for r in rows):12d} "
                f"{sum(r[1] for r in rows):10d} {max(r[2] for r in rows):10.1e} "
                f"{max(r[3] for r in rows):10.1e} {max(r[4] for r in rows):9.1e} "
                f"{max(r[5] for r in rows):7.1e}"
            )
        path = EXAMPLES / "improv_arm.json"  # 7 modules, 6 joints
        start = time.perf_counter()
        compiled = aim_to_urdf(path)
        took = time.perf_counter() - start
        print(
            f"read IMPROV and compile {path.name} (7 modules, {len(compiled.movable_joints)} "
            f"joints): {took * 1e3:.1f} ms"
        )


if __name__ == "__main__":
    sys.exit(main())
