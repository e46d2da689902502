"""Module-level calibration: serials in the AIM, the kit file, the kit kinematics (against the
compiler's URDF, finite differences and Pinocchio), locality, and the kit fit."""

import numpy as np
import pytest
from aim_forms import assembly_mapping

from modcal_pin.assembly.aim_files import load_assembly
from modcal_pin.assembly.catalog import load_catalog
from modcal_pin.assembly.compiler import compile_assembly
from modcal_pin.engine.priors import Tolerances
from modcal_pin.exceptions import InvalidValueError, ModcalError
from modcal_pin.kit.chain import KitAssembly, urdf_origins
from modcal_pin.kit.compile import compile_with_kit, predictability
from modcal_pin.kit.fit import KitProblem, calibrate_kit
from modcal_pin.kit.kit_file import Kit, kit_from_mapping, kit_yaml
from modcal_pin.kit.kit_layout import KitLayout, parameter_key
from modcal_pin.kit.parameterisation import KitMeasurements
from modcal_pin.kit.simulate import ErrorSizes, random_kit
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import exp6, log6, log6_many
from modcal_pin.yaml_files import load_yaml

CATALOG = load_catalog()
# a parent-driven revolute joint, a child-driven one (the module mounted the other way round), a
# fixed joint and a prismatic one
MIXED = {
    "name": "mixed",
    "modules": {
        "r0": {"type": "Lr1", "serial": "R-1"},
        "c0": {"type": "Lc1", "serial": "C-1"},
        "r1": {"type": "Lr1", "serial": "R-2"},
        "p0": {"type": "Lp2", "serial": "P-1"},
        "c1": {"type": "Lc2", "serial": "C-2"},
    },
    "connections": [
        {"name": "j1", "type": "Jr1", "serial": "J-1", "ports": {"r0": "(z,x)", "c0": "(-z,x)"}},
        {"name": "j2", "type": "Jr1", "serial": "J-2", "ports": {"c0": "(y,z)", "r1": "(z,x)"}},
        {"name": "v1", "type": "Jv2", "serial": "V-1", "ports": {"r1": "(-z,y)", "p0": "(-x,z)"}},
        {"name": "s1", "type": "Jp3", "serial": "S-1", "ports": {"p0": "(z,x)", "c1": "(-z,x)"}},
    ],
}


def kit_assembly(aim=MIXED):
    compiled = compile_assembly(load_assembly(aim), CATALOG)
    return compiled, KitAssembly(compiled, CATALOG)


def true_robot(compiled, ka, seed):
    """The assembly built from a random true kit, as a model measured at its leaf frames."""
    kit = random_kit(ka.types(), CATALOG, np.random.default_rng(seed))
    return from_urdf_text(
        compile_with_kit(compiled.assembly, CATALOG, kit)[0].urdf, list(compiled.leaf_frames)
    )


def random_values(ka, n, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [
            rng.uniform(0.0, 0.2, n) if d.kind == "prismatic" else rng.uniform(-3, 3, n)
            for d in ka.dyads
            if d.kind != "fixed"
        ]
    )


def test_serials_in_both_aim_forms_and_their_errors():
    a = load_assembly(MIXED)
    assert a.module_serials == ("R-1", "C-1", "R-2", "P-1", "C-2") and a.joint_serials[1] == "J-2"
    matrix = load_assembly(assembly_mapping(a, "matrix"))
    assert matrix.module_serials == a.module_serials and matrix.joint_serials == a.joint_serials
    assert load_assembly(assembly_mapping(a, "keyed")).module_serials == a.module_serials
    twice = {**MIXED, "modules": {**MIXED["modules"], "c1": {"type": "Lc2", "serial": "R-1"}}}
    with pytest.raises(InvalidValueError, match="serial 'R-1' is used twice"):
        load_assembly(twice)
    with pytest.raises(InvalidValueError, match="unknown keys \\['serail'\\]"):
        load_assembly(
            {**MIXED, "modules": {**MIXED["modules"], "c1": {"type": "Lc2", "serail": "X"}}}
        )
    wrong = Kit(modules={"R-1": ("Lc1", {}, 0.0)})
    with pytest.raises(InvalidValueError, match="serial 'R-1' is a Lr1 .* but a Lc1 in the kit"):
        compile_with_kit(a, CATALOG, wrong)


def test_nominal_kit_kinematics_are_the_compiled_urdf():
    compiled, ka = kit_assembly()
    model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
    values = random_values(ka, 20)
    assert (
        np.abs(ka.module_poses(Kit(), values)[ka.leaves[0]] - model.frame_placements(values)).max()
        < 1e-12
    )
    assert [d.driver for d in ka.dyads] == ["parent", "child", None, "parent"]


def perturbed(kit: Kit, key, k: int, h: float) -> Kit:
    modules = {
        s: (t, {f: v.copy() for f, v in so.items()}, o) for s, (t, so, o) in kit.modules.items()
    }
    connectors = {s: (t, e.copy()) for s, (t, e) in kit.connectors.items()}
    step = np.zeros(6)
    step[k] = h
    if key[0] == "socket":
        modules[key[1]][1][key[2]] = log6(exp6(modules[key[1]][1][key[2]]) @ exp6(step))
    elif key[0] == "offset":
        t, so, o = modules[key[1]]
        modules[key[1]] = (t, so, o + h)
    else:
        connectors[key[1]] = (connectors[key[1]][0], log6(exp6(connectors[key[1]][1]) @ exp6(step)))
    return Kit(modules, connectors)


def test_kit_jacobian_against_finite_differences():
    compiled, ka = kit_assembly()
    kit = random_kit(ka.types(), CATALOG, np.random.default_rng(1), ErrorSizes(2e-3, 2e-3, 2e-3))
    layout = KitLayout.of([ka])
    values = random_values(ka, 6)
    leaf = ka.leaves[0]
    J = ka.jacobian(kit, values, leaf, layout.columns)
    T = ka.module_poses(kit, values)[leaf]
    h = 1e-6
    for key, c in layout.columns.items():
        for k in range(1 if key[0] == "offset" else 6):
            moved = ka.module_poses(perturbed(kit, key, k, h), values)[leaf]
            fd = log6_many(np.linalg.inv(T) @ moved) / h
            assert np.abs(fd - J[:, :, c + k]).max() < 1e-6 * max(
                1.0, np.abs(J[:, :, c + k]).max()
            ), key


def test_kit_urdf_reproduces_the_kit_kinematics_and_a_zero_kit_the_nominal_urdf():
    compiled, ka = kit_assembly()
    assert compile_with_kit(compiled.assembly, CATALOG, Kit())[0].urdf == compiled.urdf
    zero = Kit(modules={"R-1": ("Lr1", {"+z": np.zeros(6)}, 0.0)})
    assert compile_with_kit(compiled.assembly, CATALOG, zero)[0].urdf == compiled.urdf
    kit = random_kit(ka.types(), CATALOG, np.random.default_rng(2))
    urdf = compile_with_kit(compiled.assembly, CATALOG, kit)[0].urdf
    model = from_urdf_text(urdf, list(compiled.leaf_frames))
    values = random_values(ka, 30, seed=3)
    assert (
        np.abs(model.frame_placements(values) - ka.module_poses(kit, values)[ka.leaves[0]]).max()
        < 1e-12
    )


@pytest.mark.parametrize(
    "serial, face, moved",
    [
        ("R-1", "+z", {"j1"}),  # the parent's side of a joint: that joint only
        ("R-2", "-z", {"v1"}),  # either side of a fixed joint: that joint only
        ("P-1", "-x", {"v1"}),
        ("C-1", "-z", {"j2"}),  # the child's side of a moving joint: between the axis and the
        ("C-2", "-z", {"c1_ee_joint"}),  # child's frame, so the child's outgoing origins carry it
    ],
)
def test_one_socket_error_moves_only_what_it_touches(serial, face, moved):
    compiled, ka = kit_assembly()
    kind = dict(zip(compiled.assembly.module_serials, compiled.assembly.module_types))[serial]
    kit = Kit(
        modules={serial: (kind, {face: np.array([1e-3, -2e-3, 5e-4, 1e-3, 2e-3, -1e-3])}, 0.0)}
    )
    assert set(urdf_origins(ka, kit)) == moved


def test_kit_file_round_trip_and_bad_files():
    compiled, ka = kit_assembly()
    kit = random_kit(ka.types(), CATALOG, np.random.default_rng(4))
    back = kit_from_mapping(load_yaml(kit_yaml(kit)))
    for serial, (kind, sockets, offset) in kit.modules.items():
        assert back.modules[serial][0] == kind and back.joint_offset(serial) == offset
        for face, twist in sockets.items():
            assert np.array_equal(back.socket_error(serial, face), twist)
    assert all(np.array_equal(back.connector_error(s), e) for s, (_, e) in kit.connectors.items())
    for bad, message in (
        ({"modules": {}}, "kit_calibration: 1"),
        (
            {"kit_calibration": 1, "modules": {"R-1": {"type": "Lr1", "sockets": {"+w": [0] * 6}}}},
            "socket face '\\+w'",
        ),
        (
            {"kit_calibration": 1, "connectors": {"J-1": {"type": "Jr1", "error": [0, 0]}}},
            "six numbers",
        ),
        (
            {
                "kit_calibration": 1,
                "modules": {"X": {"type": "Lr1"}},
                "connectors": {"X": {"type": "Jr1"}},
            },
            "both a module and a connector",
        ),
    ):
        with pytest.raises(ModcalError, match=message):
            kit_from_mapping(bad)
    assert parameter_key("R-1.2.+z.rx") == ("socket", "R-1.2", "+z") and parameter_key("J.dx") == (
        "connector",
        "J",
    )


def test_one_assembly_is_the_per_assembly_calibration(tmp_path):
    """The paper's case: one assembly's kit fit identifies as many parameters as calibrate does."""
    from modcal_pin import IdentifyOptions, Problem, error_layout, identify, simulate_measurements

    compiled, ka = kit_assembly()
    truth = true_robot(compiled, ka, 5)
    rng = np.random.default_rng(6)
    data = simulate_measurements(truth, random_values(ka, 40, seed=7), rng, "pose", 5e-5, 1e-4)
    data = data.transformed(exp6(np.array([0.3, -0.2, 0.1, 0.5, -1.0, 2.0])))
    options = IdentifyOptions(noise_m=5e-5, noise_rad=1e-4, max_std=0.0)
    kit_fit = calibrate_kit(KitProblem((KitMeasurements(ka, data),), known_marker=True), options)
    nominal = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
    per_assembly = identify(
        Problem(nominal, data, error_layout(nominal, offsets=True, tool=True), known_marker=True),
        options,
    )
    assert kit_fit.n_identifiable == per_assembly.statistics.n_identifiable - 6
    assert kit_fit.assemblies[0].after.rms_position_m == pytest.approx(
        per_assembly.statistics.after.rms_position_m, rel=0.02
    )


def test_a_kit_knows_when_it_cannot_predict_an_assembly():
    compiled, ka = kit_assembly()
    fitted = KitLayout.of([ka])
    other = {**MIXED, "modules": {**MIXED["modules"], "c1": {"type": "Lc2", "serial": "C-9"}}}
    _, unseen = kit_assembly(other)
    names = fitted.names
    known = Kit(std={name: 1e-5 for name in names}, covariance=(names, np.eye(len(names)) * 1e-10))
    tolerances = Tolerances(1e-3, 1e-3)
    found = predictability(known, ka, tolerances)
    assert found.predictable(1e-4) and found.std_m > 0
    assert [s.what for s in found.sources] == ["calibrated"]
    found = predictability(known, unseen, tolerances)
    assert not found.predictable(1e-4) and found.unseen and found.std_m > 1e-4
    assert found.sources[0].what == "unseen" and "C-9" in found.sources[0].names[0]


def test_kit_fit_refuses_what_cannot_be_one_kit(tmp_path, capsys):
    from modcal_pin.cli import main

    compiled, ka = kit_assembly()
    data = None
    clash = {**MIXED, "modules": {**MIXED["modules"], "c1": {"type": "Lc2", "serial": "J-1"}}}
    other = KitAssembly(
        compile_assembly(
            load_assembly(
                {
                    **clash,
                    "connections": [
                        {**c, "serial": f"{c['serial']}x"} for c in MIXED["connections"]
                    ],
                }
            ),
            CATALOG,
        ),
        CATALOG,
    )
    with pytest.raises(InvalidValueError, match="serial 'J-1' is a Lc2 .* but a Jr1"):
        calibrate_kit(KitProblem((KitMeasurements(ka, data), KitMeasurements(other, data))))
    unnamed = {**MIXED, "modules": {**MIXED["modules"], "c1": "Lc2"}}
    with pytest.raises(InvalidValueError, match="c1 have no serial"):
        KitAssembly(compile_assembly(load_assembly(unnamed), CATALOG), CATALOG)
    aim = tmp_path / "a.yaml"
    aim.write_text("name: a\nmodules: {base: Lr1}\n")
    code = main(["calibrate-kit", "--assembly", str(aim), "-o", str(tmp_path / "k.yaml")])
    err = capsys.readouterr().err
    assert code == 1 and "--assembly" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "k.yaml").exists()


def test_kit_fit_reports_validation(tmp_path):
    from modcal_pin import simulate_measurements

    compiled, ka = kit_assembly()
    truth = true_robot(compiled, ka, 8)
    rng = np.random.default_rng(9)
    fit, valid = (
        simulate_measurements(truth, random_values(ka, n, seed=s), rng, "position", 5e-5)
        for n, s in ((40, 10), (30, 11))
    )
    result = calibrate_kit(
        KitProblem((KitMeasurements(ka, fit, valid),), "position", known_marker=True)
    )
    before, after = result.assemblies[0].validation
    assert after.rms_position_m < 0.2 * before.rms_position_m and after.rms_position_m < 3e-4
    assert set(result.sockets.values()) <= {"calibrated", "partly", "not"}


def test_a_branched_assembly_is_calibrated_through_both_leaves():
    """Two leaves on one base (a frame column in the data): the fit starts millimetres away, where
    the residuals are far above the noise, and still finds what both chains identify."""
    from modcal_pin import simulate_measurements

    tree = {
        "name": "tree",
        "modules": {
            "base": {"type": "Lc1", "serial": "C-0"},
            "ra": {"type": "Lr1", "serial": "R-a"},
            "ca": {"type": "Lc1", "serial": "C-a"},
            "rb": {"type": "Lr1", "serial": "R-b"},
            "cb": {"type": "Lc1", "serial": "C-b"},
        },
        "connections": [
            {
                "name": "va",
                "type": "Jv1",
                "serial": "V-a",
                "ports": {"base": "(x,z)", "ra": "(-z,x)"},
            },
            {
                "name": "ja",
                "type": "Jr1",
                "serial": "J-a",
                "ports": {"ra": "(z,x)", "ca": "(-z,x)"},
            },
            {
                "name": "vb",
                "type": "Jv1",
                "serial": "V-b",
                "ports": {"base": "(y,z)", "rb": "(-z,x)"},
            },
            {
                "name": "jb",
                "type": "Jr1",
                "serial": "J-b",
                "ports": {"rb": "(z,x)", "cb": "(-z,x)"},
            },
        ],
    }
    compiled, ka = kit_assembly(tree)
    assert compiled.leaf_frames == ("ca_ee", "cb_ee")
    truth = true_robot(compiled, ka, 0)
    rng = np.random.default_rng(1)
    data = simulate_measurements(truth, rng.uniform(-3, 3, (30, 2)), rng, "pose", 5e-5, 1e-4)
    moved = data.transformed(exp6(np.array([0.1, 0.2, 0.3, 0.5, 0.1, -0.4])))
    result = calibrate_kit(KitProblem((KitMeasurements(ka, moved),), "pose", known_marker=True))
    fit = result.assemblies[0]
    assert result.converged and result.n_identifiable > 0
    assert fit.before.rms_position_m > 1e-3 and fit.after.rms_position_m < 1.5e-4


def test_simulate_kit_needs_serials_and_writes_a_kit(tmp_path, capsys):
    from modcal_pin.cli import main
    from modcal_pin.kit.kit_file import read_kit

    bare = tmp_path / "bare.yaml"
    bare.write_text(
        "name: bare\nmodules: {base: Lr1, arm: Lc1}\nconnections:\n"
        "  - {name: j1, type: Jr1, ports: {base: '(z,x)', arm: '(-z,x)'}}\n"
    )
    assert main(["simulate-kit", str(bare), "-o", str(tmp_path / "k.yaml")]) == 1
    assert "name no serials" in capsys.readouterr().err and not (tmp_path / "k.yaml").exists()
    named = tmp_path / "named.yaml"
    named.write_text(
        "name: named\nmodules: {base: {type: Lr1, serial: R-1}, arm: {type: Lc1, serial: C-1}}\n"
        "connections:\n  - {name: j1, type: Jr1, serial: J-1, ports: {base: '(z,x)', arm: '(-z,x)'}}\n"
    )
    assert main(["simulate-kit", str(named), "--seed", "3", "-o", str(tmp_path / "k.yaml")]) == 0
    kit = read_kit(tmp_path / "k.yaml")
    assert set(kit.modules) == {"R-1", "C-1"} and set(kit.connectors) == {"J-1"}
    assert (
        len(kit.modules["R-1"][1]) == 6
        and kit.joint_offset("R-1") != 0.0
        and kit.joint_offset("C-1") == 0.0
    )
