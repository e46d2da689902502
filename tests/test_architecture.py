"""The code keeps its shape (docs/architecture.md): data flows one way, only the CLI prints."""

import ast
from pathlib import Path

import modcal_pin

PACKAGE = Path(modcal_pin.__file__).parent
ARCHITECTURE = PACKAGE.parent / "docs" / "architecture.md"
# each module may import only modules to its left
ORDER = [
    "exceptions",
    "files",
    "yaml_files",
    "robot.spatial",
    "robot.kinematics",
    "testing",
    "robot.packages",
    "robot.structure",
    "robot.joint_limits",
    "robot.chains",
    "robot.model",
    "robot.locking",
    "robot.urdf_checks",
    "robot.loading",
    "robot.collisions",
    "robot.gravity",
    "assembly.urdf_writer",
    "assembly.template_fields",
    "assembly.catalog",
    "assembly.aim",
    "assembly.aim_files",
    "assembly.timor_geometry",
    "assembly.timor_set",
    "assembly.timor_assembly",
    "assembly.timor_files",
    "assembly.timor_compiler",
    "assembly.compiler",
    "measurements.measurement_set",
    "measurements.csv_columns",
    "measurements.measurement_files",
    "measurements.column_maps",
    "measurements.joint_values",
    "measurements.probe",
    "measurements.consistency",
    "measurements.configuration_files",
    "measurements.contacts",
    "measurements.contact_files",
    "engine.defaults",
    "engine.error_model",
    "engine.error_geometry",
    "engine.compliance",
    "engine.registration",
    "engine.regressor_columns",
    "engine.residuals",
    "engine.reduction",
    "engine.equations",
    "engine.objective",
    "engine.priors",
    "engine.options",
    "engine.parameterisation",
    "engine.robot_parameterisation",
    "engine.subspace",
    "engine.observability",
    "engine.diagnostics",
    "engine.noise_groups",
    "engine.misfit",
    "engine.judged_subspace",
    "engine.solver",
    "engine.variance_components",
    "engine.posterior",
    "engine.fitting",
    "engine.redundancy",
    "engine.result",
    "engine.identify",
    "engine.contact_parameterisation",
    "engine.contact_targets",
    "engine.mixed_parameterisation",
    "engine.contact_fit",
    "planning.simulate",
    "planning.contact_ik",
    "planning.contact_simulation",
    "planning.contact_campaign",
    "planning.prediction",
    "planning.design",
    "planning.candidates",
    "planning.pose_selection",
    "planning.plans",
    "planning.contact_design",
    "planning.contact_selection",
    "planning.contact_plans",
    "planning.contact_rehearsal",
    "kit.timor_entries",
    "kit.kit_file",
    "kit.chain",
    "kit.timor_chain",
    "kit.kit_layout",
    "kit.parameterisation",
    "kit.fit",
    "kit.compile",
    "kit.simulate",
    "output.urdf_text",
    "output.export",
    "output.overlay",
    "output.calibration",
    "output.calibrated_models",
    "output.deflection",
    "output.origin_changes",
    "output.cross_validation",
    "output.residual_rows",
    "output.contact_rows",
    "output.report",
    "ros.xacro_input",
    "ros.ur_kinematics",
    "ros.xacro_overlay",
    "ros.ik_structure",
    "ros.keep_structure",
    "view.stand_ins",
    "view.geometry",
    "view.framing",
    "view.marks",
    "view.options",
    "view.data_marks",
    "view.sag",
    "view.posing",
    "view.scene",
    "view.legend",
    "view.processes",
    "view.chromium",
    "view.html",
    "view.server",
    "view.png",
    "view.report_compliance",
    "view.report_file",
    "view.plots",
    "view.report_sections",
    "view.report_parts",
    "view.report_contacts",
    "view.report_page",
    "cli.wording",
    "cli.arguments",
    "cli.fit_options",
    "cli.demo",
    "cli.view_grammar",
    "cli.planning_grammar",
    "cli.kit_grammar",
    "cli.ros_grammar",
    "cli.parser",
    "cli.inputs",
    "cli.compliance",
    "cli.frames",
    "cli.planning",
    "cli.kits",
    "cli.report",
    "cli.ros",
    "cli.contact_calibrate",
    "cli.contact_simulate",
    "cli.contact_planning",
    "cli.calibrate",
    "cli.cross_validate",
    "cli.commands",
    "cli.entry",
]


def modules() -> dict[str, Path]:
    """Dotted name (relative to the package) -> file; package __init__ and __main__ files left
    out."""
    return {
        ".".join(p.relative_to(PACKAGE).with_suffix("").parts): p
        for p in PACKAGE.rglob("*.py")
        if p.stem not in ("__init__", "__main__")
    }


def imports_of(name: str, path: Path) -> set[str]:
    """The package modules a module imports, as dotted names relative to the package."""
    package = name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            base = package[: len(package) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
        elif (node.module or "").startswith("modcal_pin."):
            target = node.module.split(".", 1)[1]
        else:
            continue
        if target in ORDER:
            found.add(target)
        else:  # "from . import x" or "from .view import scene": the named modules
            found |= {f"{target}.{alias.name}".lstrip(".") for alias in node.names} & set(ORDER)
    return found


def test_every_module_is_placed_in_the_flow():
    assert set(modules()) == set(ORDER), sorted(set(modules()) ^ set(ORDER))


def test_imports_only_point_left():
    for name, path in modules().items():
        for imported in imports_of(name, path):
            assert ORDER.index(imported) < ORDER.index(name), f"{name} imports {imported}"


def test_only_the_cli_prints():
    for name, path in modules().items():
        if name.startswith("cli."):
            continue
        tree = ast.parse(path.read_text())
        calls = [
            n
            for n in ast.walk(tree)
            if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "print"
        ]
        assert not calls, f"{name} prints"


def test_the_architecture_document_names_every_module_in_the_flow_order():
    text = ARCHITECTURE.read_text()
    positions = []
    for name in ORDER:
        mark = f"`{name}`"
        assert mark in text, f"docs/architecture.md does not mention {mark}"
        positions.append(text.index(mark))
    assert positions == sorted(positions), (
        "docs/architecture.md lists the modules out of the flow's order"
    )
