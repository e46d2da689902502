"""The assembly and kit commands: ``aim2urdf`` (with ``--kit``), ``calibrate-kit``,
``simulate-kit``, and the truth of ``simulate --kit`` (imported when one of them runs)."""

from __future__ import annotations

import argparse
import json
import logging
from dataclasses import replace

import numpy as np

from ..assembly.aim_files import load_assembly
from ..assembly.catalog import load_catalog
from ..assembly.compiler import aim_to_urdf
from ..assembly.timor_files import is_timor_assembly, load_timor_assembly, read_assembly_file
from ..assembly.timor_set import Module
from ..exceptions import ModcalError
from ..files import refuse_overwriting_inputs, write_all_atomic
from ..kit.compile import compile_file_with_kit, predictability
from ..kit.fit import KitCalibration, KitProblem, calibrate_kit
from ..kit.kit_file import Kit, kit_yaml, read_kit
from ..kit.kit_layout import KitLayout
from ..kit.parameterisation import KitMeasurements
from ..kit.simulate import ErrorSizes, random_kit, random_timor_kit
from ..robot.loading import from_urdf_text
from ..robot.model import KinematicModel
from .fit_options import identify_options, tolerances
from .inputs import AIM_SUFFIXES, input_files, read_data

log = logging.getLogger("modcal_pin.cli")


def _with_file(path: str, action):
    """``action()``, with errors of the assembly file named by it."""
    try:
        return action()
    except ModcalError as err:
        message = str(err)
        raise type(err)(
            message if message.startswith(str(path)) else f"{path}: {message}"
        ) from None


def _compiled(aim: str, catalog_dir, kit: Kit):
    """An AIM or a Timor assembly compiled with ``kit``, and its instances."""
    return compile_file_with_kit(aim, catalog_dir, kit)


def run_aim2urdf(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs([args.output], input_files(args, "aim", "kit", "catalog"))
    if not args.kit:
        compiled = aim_to_urdf(args.aim, args.catalog)
    else:
        kit = read_kit(args.kit)
        compiled, kit_assembly = _compiled(args.aim, args.catalog, kit)
        _warn_if_unpredictable(kit, kit_assembly, args)
    write_all_atomic([(args.output, compiled.urdf)])
    print(
        f"{compiled.assembly.name}: {len(compiled.assembly.modules)} modules, "
        f"{len(compiled.movable_joints)} movable joints ({', '.join(compiled.movable_joints)}); "
        f"end-effector frames: {', '.join(compiled.leaf_frames)}"
        + (f"; instance errors of {args.kit}" if args.kit else "")
    )
    print(f"wrote {args.output}")
    return 0


def _warn_if_unpredictable(kit: Kit, kit_assembly, args) -> None:
    """A warning when a calibrated kit cannot predict the assembly to ``--accuracy-mm`` (a kit
    without a calibration record, written by hand or by simulate-kit, is taken as it is)."""
    name = kit_assembly.assembly.name
    if not (kit.std or kit.identified):
        log.info(
            "%s: the kit has no calibration record (std, identified); its values are taken as "
            "they are",
            name,
        )
        return
    accuracy_m = args.accuracy_mm * 1e-3
    found = predictability(kit, kit_assembly, tolerances(args))
    if found.predictable(accuracy_m):
        log.info(
            "%s is predictable from the kit: predicted position std %.4f mm (accuracy %.4g mm)",
            name,
            found.std_m * 1e3,
            accuracy_m * 1e3,
        )
        return
    behind = "; ".join(source.text() for source in found.sources[:3])
    log.warning(
        f"{name} is not predictable from the kit to {accuracy_m * 1e3:g} mm: the predicted "
        f"position std of its measured frames is {found.std_m * 1e3:.3g} mm ({behind}); measure "
        "it, or assemblies that pair these instances differently, and calibrate the kit again"
    )


def kit_truth(args: argparse.Namespace) -> tuple[KinematicModel, str, int]:
    """``simulate --kit``: the assembly ROBOT built from the kit's instances, its URDF, and the
    number of instance parameters it uses."""
    if not str(args.robot).lower().endswith(AIM_SUFFIXES):
        raise ModcalError(
            f"--kit needs ROBOT to be an AIM assembly file with serials; {args.robot!r} is not one"
        )
    kit = read_kit(args.kit)
    compiled, kit_assembly = _compiled(args.robot, args.catalog, kit)
    frames = ",".join(args.tool) if args.tool else None
    truth = from_urdf_text(compiled.urdf, frames, args.package_dir, source=str(args.robot))
    return truth, compiled.urdf, KitLayout.of([kit_assembly]).size


def _instances(paths, catalog_dir) -> tuple[dict[str, str], dict[str, Module]]:
    """The serials the assemblies name: {serial: catalog type} of AIMs' modules and connectors,
    {serial: module} of Timor assemblies' module instances; one serial is one type throughout."""
    types: dict[str, str] = {}
    timor: dict[str, Module] = {}
    for path in paths:
        if is_timor_assembly(read_assembly_file(path)):
            found = _with_file(path, lambda path=path: load_timor_assembly(path, catalog_dir))
            pairs = list(zip(found.serials, (m.id for m in found.modules)))
            timor.update({s: m for s, m in zip(found.serials, found.modules) if s is not None})
        else:
            assembly = _with_file(path, lambda path=path: load_assembly(path))
            pairs = list(zip(assembly.module_serials, assembly.module_types)) + list(
                zip(assembly.joint_serials, assembly.joint_types)
            )
        for serial, kind in pairs:
            if serial is None:
                continue
            if types.get(serial, kind) != kind:
                raise ModcalError(
                    f"{path}: serial {serial!r} is a {kind} here but a {types[serial]} in another "
                    "assembly; one serial is one physical instance"
                )
            types[serial] = kind
    if not types:
        raise ModcalError(
            "the assemblies name no serials; give modules and connectors a 'serial' (docs/kit.md)"
        )
    return {s: t for s, t in types.items() if s not in timor}, timor


def run_simulate_kit(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs([args.output], input_files(args) + list(args.aim))
    types, timor = _instances(args.aim, args.catalog)
    sizes = ErrorSizes(args.error_mm * 1e-3, args.error_mrad * 1e-3, args.offset_mrad * 1e-3)
    rng = np.random.default_rng(args.seed)
    kit = random_kit(types, load_catalog(args.catalog), rng, sizes) if types else Kit()
    if timor:
        kit = replace(kit, timor=random_timor_kit(timor, rng, sizes).timor)
    write_all_atomic(
        [
            (
                args.output,
                kit_yaml(
                    kit,
                    f"a random kit (seed {args.seed}): {args.error_mm:g} mm / "
                    f"{args.error_mrad:g} mrad sockets, connectors and joint placements, "
                    f"{args.offset_mrad:g} mrad joint offsets",
                ),
            )
        ]
    )
    print(
        f"drew the errors of {len(kit.modules) + len(kit.timor)} modules and "
        f"{len(kit.connectors)} connectors; "
        f"wrote {args.output}"
    )
    return 0


def run_calibrate_kit(args: argparse.Namespace) -> int:
    inputs = [path for entry in args.assembly for path in entry] + [args.kit] + list(args.suggest)
    refuse_overwriting_inputs([args.output, args.report], input_files(args) + inputs)
    start = read_kit(args.kit) if args.kit else Kit()
    entries = []
    for entry in args.assembly:
        if len(entry) not in (2, 3):
            raise ModcalError(f"--assembly {' '.join(entry)}: give AIM.yaml DATA.csv [VALID.csv]")
        compiled, kit_assembly = _compiled(entry[0], args.catalog, Kit())
        model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames), source=entry[0])
        data = read_data(args, entry[1], model)
        held_out = read_data(args, entry[2], model) if len(entry) == 3 else None
        entries.append(KitMeasurements(kit_assembly, data, held_out))
    problem = KitProblem(tuple(entries), args.measure, start, args.known_marker)
    result = calibrate_kit(problem, identify_options(args))
    suggestions = _suggestions(result.kit, args.suggest, args)
    texts = [(args.output, kit_yaml(result.kit, f"calibrated from {len(entries)} assemblies"))]
    if args.report:
        report = {**kit_report(result), "suggestions": suggestions}
        texts.append((args.report, json.dumps(report, indent=2) + "\n"))
    write_all_atomic(texts)
    _print_kit(result)
    if suggestions:
        best = suggestions[0]
        print(
            f"  measure next: {best['assembly']} (predicted std {best['predicted_std_mm']:.3g} mm; "
            f"{best['largest_source']})"
        )
    print("wrote " + ", ".join(p for p in (args.output, args.report) if p))
    return 0


def _suggestions(kit: Kit, paths, args) -> list[dict]:
    """Candidate assemblies ranked by the predicted std of their measured frames from the kit
    (what measuring them would teach it), largest first."""
    out = []
    for path in paths:
        _, kit_assembly = _compiled(path, args.catalog, kit)
        found = predictability(kit, kit_assembly, tolerances(args))
        out.append(
            {
                "assembly": str(path),
                "predicted_std_mm": found.std_m * 1e3,
                "largest_source": found.sources[0].text() if found.sources else "",
                "unseen_parameters": len(found.unseen),
            }
        )
    return sorted(out, key=lambda s: -s["predicted_std_mm"])


def _print_kit(result: KitCalibration) -> None:
    print(
        f"kit: {result.n_identifiable} of {result.layout.size} instance parameters identifiable, "
        f"{len(result.unidentifiable)} free combinations; {result.iterations} iterations, "
        f"{'converged' if result.converged else 'NOT converged'} ({result.stop_reason})"
    )
    estimated = result.noise.get("estimated", {})
    if estimated:
        parts = ", ".join(
            f"{name} {value * 1e3:.3g} {'mm' if name.startswith('position') else 'mrad'}"
            for name, value in estimated.items()
        )
        print(f"  noise estimated from the residuals: {parts} per axis")
    for warning in result.warnings:
        log.warning(warning)
    for fit in result.assemblies:
        line = (
            f"  {fit.name}: RMS position {fit.before.rms_position_m * 1e3:.4f} -> "
            f"{fit.after.rms_position_m * 1e3:.4f} mm"
        )
        if fit.validation is not None:
            line += (
                f"; validation {fit.validation[0].rms_position_m * 1e3:.4f} -> "
                f"{fit.validation[1].rms_position_m * 1e3:.4f} mm"
            )
        print(line)
    states = list(result.sockets.values())
    print(
        f"  instance sockets and placements: {states.count('calibrated')} calibrated component "
        "by component, "
        f"{states.count('partly')} in combinations with other parameters, "
        f"{states.count('not')} not at all "
        "(the report's 'sockets')"
    )


def kit_report(result: KitCalibration) -> dict:
    """The calibrate-kit report: per-assembly fit and validation, identifiable count, free
    combinations in instance terms, and per instance socket whether the data calibrated it."""
    assemblies = []
    for fit in result.assemblies:
        entry = {
            "name": fit.name,
            "registration": fit.registration.tolist(),
            "calibration": {"before": fit.before.as_dict(), "after": fit.after.as_dict()},
        }
        if fit.validation is not None:
            entry["validation"] = {
                "before": fit.validation[0].as_dict(),
                "after": fit.validation[1].as_dict(),
            }
        assemblies.append(entry)
    return {
        "n_parameters": result.layout.size,
        "n_identifiable": result.n_identifiable,
        "iterations": result.iterations,
        "converged": result.converged,
        "stop_reason": result.stop_reason,
        "sigma_scale": result.sigma_scale,
        "noise": result.noise,
        "warnings": list(result.warnings),
        "assemblies": assemblies,
        "unidentifiable": [c.text for c in result.unidentifiable],
        "sockets": result.sockets,
        "units": "SI: m and rad; registration is T_device_base of each assembly's base module",
    }
