"""The planning commands: ``select-poses`` and ``score-poses`` (imported when one of them runs)."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace

import numpy as np

from ..engine.defaults import DEFAULT_MAX_STD
from ..exceptions import ModcalError
from ..files import refuse_overwriting_inputs, write_all_atomic
from ..measurements.configuration_files import configurations_text, read_configurations
from ..planning.candidates import Workspace
from ..planning.design import Experiment
from ..planning.plans import PlanOptions, PosePlan, SetFigures, plan_poses, score_poses
from ..robot.collisions import CollisionRule, SelfCollisions
from .inputs import input_files, load_robot, robot_layout

TRACKER_CANDIDATES = 2000  # random configurations a tracker plan chooses from by default


def _workspace(args) -> Workspace:
    ranges = {}
    for text in args.joint_range:
        name, _, bounds = text.partition("=")
        low, _, high = bounds.partition(":")
        try:
            ranges[name.strip()] = (float(low), float(high))
        except ValueError:
            raise ModcalError(
                f"--joint-range {text!r}: give JOINT=LOW:HIGH (rad or m), e.g. "
                "shoulder_lift_joint=-2.0:-0.5"
            ) from None
    box = None
    if args.workspace:
        try:
            box = tuple(float(v) for v in args.workspace.split(","))
        except ValueError:
            box = ()
        if len(box) != 6:
            raise ModcalError(
                f"--workspace {args.workspace!r}: give six numbers XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX "
                "(m)"
            )
    try:
        return Workspace(ranges, box)
    except ModcalError as err:
        raise ModcalError(
            f"{'--workspace' if 'box' in str(err) else '--joint-range'}: {err}"
        ) from None


def _setup(args):
    model = load_robot(args)
    measure = args.measure or "pose"
    layout = robot_layout(args, model, offsets=args.model == "7", tool_block=args.known_marker)
    workspace = _workspace(args)
    try:
        workspace.limits(model)
    except ModcalError as err:
        raise type(err)(f"--joint-range: {err}") from None
    experiment = Experiment(
        measure=measure,
        noise_m=args.noise_mm * 1e-3,
        noise_rad=args.noise_mrad * 1e-3,
        known_base=args.known_base,
        known_marker=args.known_marker,
    )
    max_std = DEFAULT_MAX_STD if args.max_std is None else args.max_std
    options = PlanOptions(workspace=workspace, max_std=max_std, self_collision=collision_rule(args))
    return model, layout, experiment, options


def collision_rule(args: argparse.Namespace) -> CollisionRule | None:
    """The self-collision check of ``--clearance MM``, ``--srdf`` and ``--no-self-collision``."""
    if args.no_self_collision:
        return None
    try:
        clearance_mm = float(args.clearance)
    except ValueError:
        clearance_mm = float("nan")
    if not (math.isfinite(clearance_mm) and clearance_mm >= 0):
        raise ModcalError(
            f"--clearance {args.clearance!r}: give a distance in mm, a finite number >= 0"
        )
    return CollisionRule(clearance_mm * 1e-3, args.srdf)


def collision_text(check: SelfCollisions | None) -> str:
    if check is None:
        return "not checked for self-collision"
    return (
        f"clear of the robot itself by {check.rule.clearance_m * 1e3:g} mm "
        f"({len(check.pairs)} link pairs checked)"
    )


def _accuracy(figures: SetFigures) -> str:
    p = figures.predicted
    if p.model_rms_position_m is None or p.heldout_rms_position_m is None:
        return f"not predictable: {p.unidentified} direction(s) left unidentified"
    text = (
        f"model error {p.model_rms_position_m * 1e3:.4f} mm, "
        f"held-out {p.heldout_rms_position_m * 1e3:.4f} mm"
    )
    if p.model_rms_orientation_rad is not None and p.heldout_rms_orientation_rad is not None:
        text += (
            f"; orientation {p.model_rms_orientation_rad * 1e3:.4f} mrad, held-out "
            f"{p.heldout_rms_orientation_rad * 1e3:.4f} mrad"
        )
    return text


def _indices(figures: SetFigures) -> str:
    o = figures.observability
    d = f"{o.D:.2f}" if np.isfinite(o.D) else "-inf"
    return (
        f"O1 {o.O1:.4g}, O2 {o.O2:.4g}, O3 {o.O3:.4g}, O4 {o.O4:.4g}, O5 {o.O5:.4g}, D {d} "
        f"({o.rank} of {o.expected_rank} robot directions)"
    )


def _table_sizes(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ModcalError(
            f"--table {text!r}: give comma-separated numbers of poses, e.g. 10,15,20"
        ) from None


def run_select_poses(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs(
        [args.output, args.report], input_files(args, "robot", "keep", "srdf")
    )
    candidates = TRACKER_CANDIDATES if args.candidates is None else args.candidates
    if args.choose > candidates:
        raise ModcalError(
            f"--choose {args.choose}: it must be from 1 to --candidates ({candidates})"
        )
    table = _table_sizes(args.table)
    model, layout, experiment, options = _setup(args)
    keep = read_configurations(args.keep, model) if args.keep else None
    options = replace(
        options, n_candidates=candidates, criterion=args.criterion, keep=keep, table=table
    )
    plan = plan_poses(
        model, layout, args.choose, np.random.default_rng(args.seed), experiment, options
    )
    report = _plan_report(args, model, plan, experiment)
    write_all_atomic(
        [(args.output, configurations_text(model.joints, plan.values))]
        + ([(args.report, json.dumps(report, indent=2) + "\n")] if args.report else [])
    )
    kept = f" after the {plan.n_kept} kept" if plan.n_kept else ""
    print(
        f"{model.name}: chose {args.choose} of {plan.n_candidates} candidates{kept} by "
        f"{args.criterion} "
        f"({plan.selection.passes} exchange passes, {plan.selection.swaps} swaps, "
        f"{plan.time_s:.2f} s); "
        f"{plan.dimension} identifiable directions ({plan.n_registration} of them registration)"
    )
    print(f"candidates: {collision_text(plan.self_collision)}")
    print(f"chosen set:      {_indices(plan.chosen)}")
    print(f"best random set: {_indices(plan.random_best)}")
    print(
        f"predicted after calibration ({experiment.measure} data, noise {args.noise_mm:g} mm"
        + (f" / {args.noise_mrad:g} mrad" if experiment.measure == "pose" else "")
        + "):"
    )
    print(f"  chosen {args.choose:>3}: {_accuracy(plan.chosen)}")
    print(
        f"  random {args.choose:>3}: {_accuracy(plan.random_best)} (best of the random sets by "
        f"{args.criterion})"
    )
    for size, figures in plan.table.items():
        print(f"  chosen {size:>3}: {_accuracy(figures)}")
    print("wrote " + ", ".join(p for p in (args.output, args.report) if p))
    return 0


def _plan_report(args, model, plan: PosePlan, experiment: Experiment) -> dict:
    return {
        "robot": model.name,
        "frames": list(model.frames),
        "measure": experiment.measure,
        "criterion": args.criterion,
        "choose": args.choose,
        "candidates": plan.n_candidates,
        "kept": plan.n_kept,
        "seed": args.seed,
        "model": args.model,
        "known_base": args.known_base,
        "known_marker": args.known_marker,
        "noise": {"position_m": experiment.noise_m, "orientation_rad": experiment.noise_rad},
        "observability": plan.chosen.observability.as_dict(),
        "predicted": plan.chosen.predicted.as_dict(),
        "random_best": plan.random_best.as_dict(),
        "table": [{"k": size, **figures.as_dict()} for size, figures in plan.table.items()],
        "selection": {
            "passes": plan.selection.passes,
            "swaps": plan.selection.swaps,
            "score": plan.selection.score,
            "time_s": plan.time_s,
        },
        "dimension": plan.dimension,
        "registration_dimension": plan.n_registration,
        "self_collision": collision_report(plan.self_collision),
    }


def collision_report(check: SelfCollisions | None) -> dict:
    if check is None:
        return {"checked": False}
    return {
        "checked": True,
        "clearance_m": check.rule.clearance_m,
        "srdf": None if check.rule.srdf is None else str(check.rule.srdf),
        "pairs": [list(p) for p in check.pairs],
        "excluded": {why: [list(p) for p in pairs] for why, pairs in check.excluded.items()},
    }


def scored_collisions(check: SelfCollisions | None, colliding: dict) -> dict:
    """A score report's ``self_collision`` section: the check, and the rows that collide."""
    rows = [
        {"row": row, "links": list(c.links), "distance_m": c.distance_m}
        for row, c in colliding.items()
    ]
    return {**collision_report(check), "colliding_rows": rows}


def run_score_poses(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs([args.report], input_files(args, "robot", "poses_file", "srdf"))
    model, layout, experiment, options = _setup(args)
    values = read_configurations(args.poses_file, model)
    score = score_poses(
        model, layout, values, np.random.default_rng(args.seed), experiment, options
    )
    design = score.design
    print(
        f"{model.name}: {len(values)} configurations, {experiment.measure} data of "
        f"{', '.join(model.frames)}; "
        f"{design.dimension} identifiable directions ({design.n_registration} of them registration)"
    )
    print(f"observability: {_indices(score.figures)}")
    print(f"predicted after calibration: {_accuracy(score.figures)}")
    print_colliding(score.self_collision, score.colliding, len(values))
    if args.report:
        report = {
            "robot": model.name,
            "n_poses": len(values),
            **score.figures.as_dict(),
            "self_collision": scored_collisions(score.self_collision, score.colliding),
        }
        write_all_atomic([(args.report, json.dumps(report, indent=2) + "\n")])
        print(f"wrote {args.report}")
    return 0


def print_colliding(check: SelfCollisions | None, colliding: dict, n: int) -> None:
    """The rows (1-based, as a spreadsheet counts data rows) that collide with the robot."""
    if check is None:
        print("self-collision: not checked")
        return
    clearance = check.rule.clearance_m * 1e3
    print(
        f"self-collision: {len(colliding)} of {n} configurations collide or come closer than "
        f"{clearance:g} mm ({len(check.pairs)} link pairs checked)"
    )
    for row, closest in colliding.items():
        a, b = closest.links
        print(f"  row {row + 1}: {a} - {b} at {closest.distance_m * 1e3:.1f} mm")
