"""Kit calibration of Timor module instances: the instance chain against the compiled URDF and
finite differences, the kit file's Timor entries, a campaign of IMPROV assemblies predicting an
assembly never measured, and the command line's errors."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from modcal_pin import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.assembly.timor_compiler import compile_timor_assembly
from modcal_pin.assembly.timor_files import load_timor_assembly
from modcal_pin.cli import main
from modcal_pin.engine.error_model import ErrorLayout
from modcal_pin.engine.priors import Tolerances
from modcal_pin.exceptions import ModcalError
from modcal_pin.kit.compile import predictability
from modcal_pin.kit.fit import KitProblem, calibrate_kit
from modcal_pin.kit.kit_file import Kit, kit_from_mapping, kit_yaml
from modcal_pin.kit.kit_layout import KitLayout, parameter_key
from modcal_pin.kit.parameterisation import KitMeasurements
from modcal_pin.kit.simulate import ErrorSizes, Mounting, measure_mounting, random_timor_kit
from modcal_pin.kit.timor_chain import compile_timor_with_kit
from modcal_pin.kit.timor_entries import TimorInstance
from modcal_pin.measurements.measurement_files import write_csv
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import exp6, log6_many

pytest.importorskip("timor_sample_robots", reason="the IMPROV set comes from timor-python's wheel")

ANGLED = Path(__file__).parent / "data" / "timor" / "angled" / "modules.json"
EXAMPLES = Path(__file__).parent.parent / "examples" / "timor"
REVERSED = {  # a two-joint module fastened by its distal connector: joints crossed backwards
    "moduleSet": "angled",
    "moduleOrder": ["base", "RP", "link", "tool"],
    "moduleConnection": [
        [0, "out", 1, "RP_out"],
        [1, "RP_in", 2, "link_in"],
        [2, "link_out", 3, "tool_in"],
    ],
    "baseConnection": [[0, "base", 0]],
    "serials": {"0": "B", "1": "RP-7", "2": "L", "3": "T"},
}
# 4 revolute joints and 1 prismatic between links of the primitive set, each module a serial
PRIMITIVE = {
    **json.loads((EXAMPLES / "primitive_arm.json").read_text()),
    "serials": {str(k): f"P-{k}" for k in range(9)},
}
TREE = {  # two branches, a measured frame at each free end
    "moduleSet": "angled",
    "moduleOrder": ["base", "RP", "tee", "RP", "tool", "link", "tool"],
    "moduleConnection": [
        [0, "out", 1, "RP_in"],
        [1, "RP_out", 2, "tee_in"],
        [2, "tee_left", 3, "RP_in"],
        [3, "RP_out", 4, "tool_in"],
        [2, "tee_right", 5, "link_in"],
        [5, "link_out", 6, "tool_in"],
    ],
    "serials": {str(k): f"T-{k}" for k in range(7)},
}
SERIALS = {
    "1": "B-1",
    "21": "A-21",
    "22": "A-22",
    "23": "A-23",
    "4": "L-4",
    "5": "L-5",
    "12": "E-12",
}
NOISE_M, NOISE_RAD = 5e-5, 1e-4


def improv(order: list[str]) -> dict:
    """An IMPROV chain of the kit's instances in ``order`` (module IDs), serials by module."""
    return {
        "moduleSet": "IMPROV",
        "moduleOrder": order,
        "serials": {str(k): SERIALS[m] for k, m in enumerate(order)},
    }


ORDERS = [  # base, three two-joint modules and two links in several orders, then the hand
    ["1", "21", "4", "22", "5", "23", "12"],
    ["1", "22", "5", "23", "4", "21", "12"],
    ["1", "23", "4", "21", "5", "22", "12"],
    ["1", "21", "22", "4", "23", "5", "12"],
    ["1", "22", "4", "5", "21", "23", "12"],
    ["1", "23", "21", "5", "4", "22", "12"],
]
NEW_ORDER = ["1", "22", "21", "4", "5", "23", "12"]


def _kit_assembly(source, catalog=None, kit=None):
    return compile_timor_with_kit(load_timor_assembly(source, catalog), kit or Kit())


def _updated(kit: Kit, layout: KitLayout, dx: np.ndarray) -> Kit:
    """``kit`` with the step ``dx`` composed on (twists right-multiplied, offsets added)."""
    timor: dict = {}
    for key, c in layout.columns.items():
        kind, serial, element = key
        old = kit.timor[serial]
        entry = timor.setdefault(serial, TimorInstance(old.module, {}, {}, {}))
        if kind == "timor_offset":
            entry.offsets[element] = kit.timor_offset(key) + dx[c]
        else:
            table = entry.connectors if kind == "timor_connector" else entry.joints
            moved = exp6(kit.timor_twist(key)) @ exp6(dx[c : c + 6])
            table[element] = log6_many(moved[None])[0]
    return Kit(timor=timor)


@pytest.mark.parametrize("source", ["improv", "reversed", "primitive", "tree"])
def test_instance_chain_equals_the_compiled_urdf_and_finite_differences(source):
    data, catalog = {
        "improv": (improv(ORDERS[1]), None),
        "reversed": (REVERSED, ANGLED),
        "primitive": (PRIMITIVE, None),
        "tree": (TREE, ANGLED),
    }[source]
    nominal, ka = _kit_assembly(data, catalog)
    assert nominal.urdf == compile_timor_assembly(load_timor_assembly(data, catalog)).urdf
    rng = np.random.default_rng(5)
    modules = {s: m for s, m in zip(ka.assembly.serials, ka.assembly.modules)}
    kit = random_timor_kit(modules, rng, ErrorSizes(1e-2, 1e-2, 1e-2))
    compiled, _ = _kit_assembly(data, catalog, kit)
    model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
    q = rng.uniform(-1.0, 1.0, (6, len(ka.joint_names)))
    layout = KitLayout.of([ka])
    assert any(key[0] == "timor_offset" for key in layout.keys)
    assert len(ka.leaves) == (2 if source == "tree" else 1)
    if source == "primitive":
        assert ka.prismatic() and ka.prismatic() <= set(layout.keys)
    for leaf in ka.leaves:
        poses = ka.module_poses(kit, q)[leaf]
        assert np.abs(model.frame_placements(q, leaf) - poses).max() < 1e-12
        J = ka.jacobian(kit, q, leaf, layout.columns)
        h, J_fd = 1e-7, np.zeros_like(J)
        for i in range(layout.size):
            dx = np.zeros(layout.size)
            dx[i] = h
            moved = ka.module_poses(_updated(kit, layout, dx), q)[leaf]
            J_fd[:, :, i] = log6_many(np.linalg.inv(poses) @ moved) / h
        assert np.abs(J - J_fd).max() < 1e-6


def test_kit_file_round_trips_timor_instances_and_names():
    _, ka = _kit_assembly(improv(ORDERS[0]))
    modules = {s: m for s, m in zip(ka.assembly.serials, ka.assembly.modules)}
    kit = random_timor_kit(modules, np.random.default_rng(1))
    import yaml

    back = kit_from_mapping(yaml.safe_load(kit_yaml(kit)))
    layout = KitLayout.of([ka])
    assert np.array_equal(layout.values(back), layout.values(kit))
    assert back.type_of("A-21") == "21"
    for name in layout.names:
        assert parameter_key(name) in layout.columns


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"module": "21", "joints": {"21_joint_1": [0, 0]}}, "six numbers"),
        ({"module": "21", "joint_offsets": {"21_joint_1": "x"}}, "finite number"),
        ({"connectors": {}}, "expected a mapping with 'module'"),
        ({"module": "21", "joints": [1]}, "'joints' must map element IDs"),
    ],
)
def test_bad_timor_kit_entries_are_named(entry, message):
    with pytest.raises(ModcalError, match=message):
        kit_from_mapping({"kit_calibration": 1, "timor_modules": {"A-21": entry}})
    clash = {"kit_calibration": 1, "timor_modules": {"X": {"module": "4"}}}
    with pytest.raises(ModcalError, match="both a Timor module and a cube module"):
        kit_from_mapping({**clash, "connectors": {"X": {"type": "Jr1"}}})


def _measure(truth: Kit, order: list[str], poses: int, rng, marker: bool = False) -> tuple:
    compiled, ka = _kit_assembly(improv(order), kit=truth)
    model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
    device = exp6(np.r_[rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi, 3)])
    offset = exp6(np.r_[rng.normal(0, 0.05, 3), rng.normal(0, 0.3, 3)]) if marker else np.eye(4)
    mounting = Mounting(poses, NOISE_M, NOISE_RAD, device, offset)  # identity: the tool measured
    return ka, measure_mounting(model, mounting, rng), mounting


def _held_out(kit: Kit, truth: Kit, order: list[str], rng) -> float:
    """The new order's held-out position RMS compiled from ``kit`` over that from the truth."""
    _, fit, mounting = _measure(truth, order, 20, rng)
    compiled, _ = _kit_assembly(improv(order), kit=truth)
    valid = measure_mounting(
        from_urdf_text(compiled.urdf, list(compiled.leaf_frames)),
        Mounting(100, NOISE_M, NOISE_RAD, mounting.device),
        rng,
    )
    rms = []
    for source in (kit, truth):
        compiled, _ = _kit_assembly(improv(order), kit=source)
        model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
        options = IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD)
        result = identify(Problem(model, fit, ErrorLayout(()), known_marker=True), options)
        rms.append(evaluate(model, valid, "pose", result.registration.fitted).rms_position_m)
    return rms[0] / rms[1]


def test_six_improv_assemblies_predict_a_seventh_to_the_noise_floor():
    rng = np.random.default_rng(3)
    _, ka = _kit_assembly(improv(ORDERS[0]))
    modules = {s: m for s, m in zip(ka.assembly.serials, ka.assembly.modules)}
    truth = random_timor_kit(modules, rng)
    entries = []
    for order in ORDERS:
        ka, data, _ = _measure(truth, order, 25, rng)
        entries.append(KitMeasurements(ka, data))
    options = IdentifyOptions(tolerances=Tolerances(1e-3, 1e-3))
    result = calibrate_kit(KitProblem(tuple(entries), known_marker=True), options)
    assert result.converged
    assert set(result.kit.timor) == set(SERIALS.values())
    _, new = _kit_assembly(improv(NEW_ORDER), kit=result.kit)
    verdict = predictability(result.kit, new, Tolerances(1e-3, 1e-3))
    assert verdict.predictable(1e-4), verdict
    ratio = _held_out(result.kit, truth, NEW_ORDER, rng)
    assert ratio <= 1.5, ratio
    assert _held_out(Kit(), truth, NEW_ORDER, rng) > 10 * ratio  # the nominal kit is far off


def _write_orders(folder: Path, orders: list[list[str]]) -> list[Path]:
    paths = []
    for k, order in enumerate(orders):
        path = folder / f"arm{k + 1}.json"
        path.write_text(json.dumps(improv(order)))
        paths.append(path)
    return paths


def test_commands_calibrate_a_timor_kit_and_compile_a_new_assembly(tmp_path, capsys):
    *measured, new = _write_orders(tmp_path, ORDERS[:4] + [NEW_ORDER])
    truth = tmp_path / "truth.yaml"
    assert main(["simulate-kit", *map(str, measured), "-o", str(truth)]) == 0
    flags = ["--tolerance-mm", "1", "--tolerance-mrad", "1"]
    assemblies = []
    for k, path in enumerate(measured):
        data = tmp_path / f"arm{k + 1}.csv"
        device = f"--device-frame=0.5,-0.2,0.1,0.3,-1.0,{k}"
        tool = ["--tool", "12.12.12_distal_connector", "--poses", "25", "--seed", str(k), device]
        assert main(["simulate", str(path), "--kit", str(truth), *tool, "-o", str(data)]) == 0
        assemblies += ["--assembly", str(path), str(data)]
    kit = tmp_path / "kit.yaml"
    run = ["calibrate-kit", *assemblies, "--known-marker", *flags, "-o", str(kit)]
    assert main(run) == 0
    assert "A-21:joint:21_joint_1.joint_offset" in kit.read_text()
    capsys.readouterr()
    urdf = tmp_path / "new.urdf"
    assert main(["aim2urdf", str(new), "--kit", str(kit), *flags, "-o", str(urdf)]) == 0
    assert "not predictable" not in capsys.readouterr().err
    truth_urdf = tmp_path / "truth.urdf"
    assert main(["aim2urdf", str(new), "--kit", str(truth), "-o", str(truth_urdf)]) == 0
    names = ["12.12.12_distal_connector"]
    calibrated = from_urdf_text(urdf.read_text(), names)
    true_model = from_urdf_text(truth_urdf.read_text(), names)
    q = np.random.default_rng(0).uniform(-1.0, 1.0, (50, 6))
    true = true_model.frame_placements(q, 0)[:, :3, 3]
    nominal = from_urdf_text(compile_timor_assembly(load_timor_assembly(new)).urdf, names)
    misfit = [
        _registered_rms(m.frame_placements(q, 0)[:, :3, 3], true) for m in (calibrated, nominal)
    ]
    assert misfit[0] < 5e-5 and misfit[1] > 1e-3, misfit  # metres, after a rigid registration


def _registered_rms(points: np.ndarray, target: np.ndarray) -> float:
    """The RMS distance [m] of ``points`` (N, 3) from ``target`` after the best rigid motion."""
    a, b = points - points.mean(axis=0), target - target.mean(axis=0)
    U, _, Vt = np.linalg.svd(a.T @ b)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return float(np.sqrt(np.mean(np.sum((a @ U @ D @ Vt - b) ** 2, axis=1))))


def test_timor_kit_errors_are_one_line(tmp_path, capsys):
    no_serial, twice, clash = improv(ORDERS[0]), improv(ORDERS[0]), improv(ORDERS[1])
    del no_serial["serials"]["3"]
    twice["serials"]["2"] = "A-21"
    serials = clash["serials"]
    serials["1"], serials["5"] = serials["5"], serials["1"]  # swapped
    for name, content in (("no_serial", no_serial), ("twice", twice), ("clash", clash)):
        (tmp_path / f"{name}.json").write_text(json.dumps(content))
    kit, out = tmp_path / "empty.yaml", tmp_path / "out.urdf"
    kit.write_text("kit_calibration: 1\n")
    for name, message in (
        ("no_serial", "no serial for module 3 (22)"),
        ("twice", "serial 'A-21' is given to module 1 (21) and to module 2 (4)"),
    ):
        assert (
            main(["aim2urdf", str(tmp_path / f"{name}.json"), "--kit", str(kit), "-o", str(out)])
            == 1
        )
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    assert not out.exists()
    first = _write_orders(tmp_path, ORDERS[:1])[0]
    rng = np.random.default_rng(0)
    _, ka = _kit_assembly(improv(ORDERS[0]))
    truth = random_timor_kit({s: m for s, m in zip(ka.assembly.serials, ka.assembly.modules)}, rng)
    for k in range(2):
        write_csv(tmp_path / f"d{k}.csv", _measure(truth, ORDERS[k], 5, rng)[1])
    run = ["calibrate-kit", "--assembly", str(first), str(tmp_path / "d0.csv"), "--assembly"]
    run += [str(tmp_path / "clash.json"), str(tmp_path / "d1.csv"), "-o", str(tmp_path / "k.yaml")]
    assert main(run) == 1
    err = capsys.readouterr().err.strip()
    assert (
        "serial 'A-21' is a 22 in assembly 'clash' but a 21" in err and len(err.splitlines()) == 1
    ), err
    assert not (tmp_path / "k.yaml").exists()


def test_the_verdict_counts_what_an_unknown_marker_absorbs():
    """With a marker at an unknown offset on the tool, the tool connector's own error is never
    seen; the new arm's marker absorbs it too, and the verdict says so when told."""
    rng = np.random.default_rng(7)
    _, ka = _kit_assembly(improv(ORDERS[0]))
    truth = random_timor_kit(dict(zip(ka.assembly.serials, ka.assembly.modules)), rng)
    entries = [KitMeasurements(*_measure(truth, o, 25, rng, marker=True)[:2]) for o in ORDERS]
    options = IdentifyOptions(tolerances=Tolerances(1e-3, 1e-3))
    result = calibrate_kit(KitProblem(tuple(entries)), options)
    _, new = _kit_assembly(improv(NEW_ORDER), kit=result.kit)
    with_marker = predictability(result.kit, new, Tolerances(1e-3, 1e-3), known_marker=False)
    frame_itself = predictability(result.kit, new, Tolerances(1e-3, 1e-3))
    assert with_marker.predictable(1e-4) and not frame_itself.predictable(1e-4)
    assert any(
        "E-12:connector:12_distal_connector" in n for s in frame_itself.sources for n in s.names
    )


@pytest.mark.slow
def test_kit_campaign_example_predicts_arm_7_to_its_noise_floor():
    script = Path(__file__).parent.parent / "examples" / "timor" / "kit_campaign.py"
    done = subprocess.run(
        [sys.executable, str(script), "--seeds", "1"], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    rows = re.findall(r"^ ?(\d) .* ([\d.]+)x \(([\d.]+)x\)", done.stdout, re.MULTILINE)
    ratios = {int(m): float(worst) for m, _, worst in rows}
    assert sorted(ratios) == [3, 4, 5, 6] and ratios[6] <= 1.5 < ratios[3], done.stdout
