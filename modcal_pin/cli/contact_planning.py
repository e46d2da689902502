"""``select-poses`` and ``score-poses`` with contacts: ``--contacts KIND`` plans touches (a contact
file) instead of tracker poses, and a contact file given to ``score-poses`` is scored as calibrate
will fit it; everything else goes on to :mod:`modcal_pin.cli.planning`."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np

from ..engine.contact_parameterisation import KnownTargets
from ..engine.defaults import CONTACT_MAX_STD
from ..exceptions import ModcalError
from ..files import refuse_overwriting_inputs, write_all_atomic
from ..measurements.contact_files import contacts_text, is_contact_file, read_contacts
from ..planning.contact_design import ContactPrediction
from ..planning.contact_plans import (
    ContactPlan,
    ContactPlanOptions,
    ContactTargets,
    drawn_targets,
    plan_contacts,
    score_contacts,
)
from ..planning.contact_simulation import Plane
from . import planning
from .contact_calibrate import known_planes, known_points
from .contact_simulate import tool_point
from .inputs import input_files, load_robot, robot_layout

CONTACT_FLAGS = ("base", "marker", "plane", "point", "targets", "distance_mm")
TRACKER_FLAGS = ("keep", "joint_range", "workspace", "known_base", "measure")
CONTACT_CANDIDATES = 600  # touches (or pairs) found by default
DEFAULT_TARGETS = 3


def replace_namespace(args: argparse.Namespace, **changes: object) -> argparse.Namespace:
    """A copy of ``args`` with ``changes``."""
    return argparse.Namespace(**{**vars(args), **changes})


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _given(args: argparse.Namespace, names: tuple[str, ...]) -> list[str]:
    return [_flag(n) for n in names if getattr(args, n, None)]


def run_select_poses(args: argparse.Namespace) -> int:
    if not args.contacts:
        if _given(args, CONTACT_FLAGS):
            raise ModcalError(f"{', '.join(_given(args, CONTACT_FLAGS))}: for --contacts plans")
        return planning.run_select_poses(replace_namespace(args, criterion=args.criterion or "I"))
    return _select_contacts(args)


def run_score_poses(args: argparse.Namespace) -> int:
    if is_contact_file(args.poses_file):
        return _score_contacts(args)
    if _given(args, CONTACT_FLAGS):
        raise ModcalError(
            f"{', '.join(_given(args, CONTACT_FLAGS))}: for a contact file (a 'kind' column); "
            f"{args.poses_file} holds configurations"
        )
    return planning.run_score_poses(args)


def _options(args: argparse.Namespace) -> ContactPlanOptions:
    """The plan's options from the command line (checked)."""
    tracker = [f for f in _given(args, TRACKER_FLAGS) if f != "--joint-range" or args.joint_range]
    if tracker:
        raise ModcalError(f"{', '.join(tracker)}: for tracker plans, not for contacts")
    criterion = getattr(args, "criterion", None) or "D"
    if criterion not in ("I", "D"):
        raise ModcalError(f"--criterion {criterion}: contacts are chosen by I or D")
    marker = tool_point(args.marker)
    if args.known_marker and any(marker):
        raise ModcalError(
            f"--known-marker with --marker {args.marker}: a known marker is the frame's origin; "
            "a tool point elsewhere is estimated (drop --known-marker)"
        )
    candidates = getattr(args, "candidates", None)
    return ContactPlanOptions(
        n_candidates=CONTACT_CANDIDATES if candidates is None else candidates,
        criterion=criterion,
        max_std=CONTACT_MAX_STD if args.max_std is None else args.max_std,
        noise=(args.noise_mm * 1e-3, args.noise_mrad * 1e-3),
        known_marker=args.known_marker,
        marker=marker,
        self_collision=planning.collision_rule(args),
    )


def _targets(args: argparse.Namespace, model, rng: np.random.Generator, marker) -> ContactTargets:
    """What the touches aim at: the bar, the given planes or points, or drawn ones."""
    kind = args.contacts
    if kind == "distance":
        if _given(args, ("plane", "point", "targets")):
            raise ModcalError(
                f"{', '.join(_given(args, ('plane', 'point', 'targets')))}: not "
                "for distance pairs (each chosen pair is its own target)"
            )
        if args.distance_mm is None or not (np.isfinite(args.distance_mm) and args.distance_mm > 0):
            raise ModcalError(
                "--contacts distance needs --distance-mm L, the ballbar's length in mm (> 0)"
            )
        return ContactTargets(kind, length_m=args.distance_mm * 1e-3)
    wrong, right = ("point", "plane") if kind != "point" else ("plane", "point")
    if getattr(args, wrong):
        raise ModcalError(f"--{wrong}: {kind} touches aim at {right}s (--{right})")
    if args.distance_mm is not None:
        raise ModcalError("--distance-mm: for --contacts distance")
    if getattr(args, right):
        if args.targets is not None:
            raise ModcalError(f"--targets {args.targets}: give --{right} targets or draw them")
        if kind == "point":
            return ContactTargets(kind, points=known_points(args.point), known=True)
        planes = {n: Plane(v[0], v[1]) for n, v in known_planes(args.plane).items()}
        return ContactTargets(kind, planes=planes, axis=args.axis, known=True)
    n = DEFAULT_TARGETS if args.targets is None else args.targets
    if n < 1:
        raise ModcalError(f"--targets {n}: draw at least 1 plane or point")
    return replace(drawn_targets(model, kind, n, rng, np.asarray(marker)), axis=args.axis)


def _select_contacts(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs([args.output, args.report], input_files(args, "robot", "srdf"))
    options = _options(args)
    model = load_robot(args)
    if len(model.frames) > 1:
        raise ModcalError(
            f"select-poses --contacts plans the touches of one frame; got --tool "
            f"{','.join(model.frames)} (plan each frame on its own; score-poses and calibrate "
            "take a file whose 'frame' column names each row's)"
        )
    layout = robot_layout(args, model, offsets=args.model == "7")
    rng = np.random.default_rng(args.seed)
    targets = _targets(args, model, rng, options.marker)
    plan = plan_contacts(model, layout, targets, args.choose, rng, options)
    report = _plan_report(args, model.name, plan, targets, options)
    write_all_atomic(
        [(args.output, contacts_text(plan.touches))]
        + ([(args.report, json.dumps(report, indent=2) + "\n")] if args.report else [])
    )
    unit = "pairs" if targets.kind == "distance" else f"{targets.kind} touches"
    names = list(targets.planes or targets.points)
    aim = (
        f" of {', '.join(names)} ({'given' if targets.known else f'drawn with seed {args.seed}'}"
        f", {'known to' if targets.known else 'estimated by'} calibrate)"
        if names
        else f" of a {(targets.length_m or 0.0) * 1e3:g} mm ballbar"
    )
    selection = plan.selection
    print(
        f"{model.name}: chose {args.choose} of {plan.n_candidates} candidate {unit}{aim} by "
        f"count, then {options.criterion} ({selection.passes} exchange passes, "
        f"{selection.swaps} swaps, {plan.time_s:.2f} s)"
    )
    print(f"candidates: {planning.collision_text(plan.self_collision)}")
    print(f"predicted after calibration ({_noise(options)}):")
    print(f"  chosen {args.choose:>3}: {_figures(plan.predicted, True)}")
    print(f"  random {args.choose:>3}: {_figures(plan.random_median, True)} (the median set)")
    print("wrote " + ", ".join(p for p in (args.output, args.report) if p))
    return 0


def _noise(options: ContactPlanOptions) -> str:
    noise_m, noise_rad = options.noise
    return f"noise {noise_m * 1e3:g} mm / {noise_rad * 1e3:g} mrad, max_std {options.max_std:g}"


def _figures(p: ContactPrediction, pool: bool) -> str:
    found = p.identified
    text = f"{found.count} directions identified"
    if pool:
        text += f" (the candidates: {p.pool_directions})"
    text += (
        f" [{found.registration} tool point and targets, {found.robot} robot], "
        f"{found.left_out} left out at max_std; FK error {p.fk_rms_m * 1e3:.4f} mm after a rigid "
        "registration; held-out "
    )
    parts = []
    for kind, figures in p.heldout.items():
        part = f"{kind} {figures['rms_m'] * 1e3:.4f} mm"
        if "rms_rad" in figures:
            part += f" / {figures['rms_rad'] * 1e3:.4f} mrad"
        parts.append(part)
    return text + ", ".join(parts)


def _plan_report(
    args: argparse.Namespace,
    robot: str,
    plan: ContactPlan,
    targets: ContactTargets,
    options: ContactPlanOptions,
) -> dict:
    return {
        "robot": robot,
        "frames": list(args.tool),
        "base_frame": args.base,
        "contacts": targets.kind,
        "targets": targets.as_dict(),
        "marker": list(options.marker),
        "known_marker": options.known_marker,
        "criterion": options.criterion,
        "choose": args.choose,
        "candidates": plan.n_candidates,
        "seed": args.seed,
        "model": args.model,
        "noise": {"position_m": options.noise[0], "orientation_rad": options.noise[1]},
        "max_std": options.max_std,
        "predicted": plan.predicted.as_dict(),
        "random_median": plan.random_median.as_dict(),
        "selection": {
            "passes": plan.selection.passes,
            "swaps": plan.selection.swaps,
            "identified": plan.selection.count,
            "score": plan.selection.score,
            "time_s": plan.time_s,
        },
        "self_collision": planning.collision_report(plan.self_collision),
    }


def _score_contacts(args: argparse.Namespace) -> int:
    refuse_overwriting_inputs([args.report], input_files(args, "robot", "poses_file", "srdf"))
    options = _options(args)
    model = load_robot(args)
    touches = read_contacts(args.poses_file)  # SI, as select-poses writes it
    layout = robot_layout(args, model, offsets=args.model == "7")
    known = KnownTargets(known_planes(args.plane), known_points(args.point))
    score = score_contacts(model, layout, touches, known, options)
    kinds = ", ".join(f"{len(touches.rows_of(k))} {k}" for k in dict.fromkeys(touches.kinds))
    print(f"{model.name}: {kinds} touches of {', '.join(model.frames)}; {_noise(options)}")
    print(f"predicted after calibration: {_figures(score.predicted, False)}")
    missing = score.unidentified
    found = score.predicted.identified
    if missing:
        shown = "; ".join(c.text for c in missing[:3])
        print(
            f"not identified: {found.basis.shape[0] - found.count} directions, e.g. {shown} "
            "(the report's 'unidentified')"
        )
    planning.print_colliding(score.self_collision, score.colliding, len(touches))
    if args.report:
        report = {
            "robot": model.name,
            "n_touches": len(touches),
            "noise": {"position_m": options.noise[0], "orientation_rad": options.noise[1]},
            "max_std": options.max_std,
            "predicted": score.predicted.as_dict(),
            "unidentified": [c.text for c in missing],
            "self_collision": planning.scored_collisions(score.self_collision, score.colliding),
        }
        write_all_atomic([(args.report, json.dumps(report, indent=2) + "\n")])
        print(f"wrote {args.report}")
    return 0
