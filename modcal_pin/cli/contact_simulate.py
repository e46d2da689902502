"""``modcal simulate --contacts``: a true robot touching drawn planes, points or ballbar pairs, the
touches written as a contact file (and held-out ones, the true robot and the true targets)."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..engine.error_geometry import apply_errors
from ..exceptions import ModcalError
from ..files import refuse_overwriting_inputs, write_all_atomic
from ..measurements.contact_files import contacts_text, read_contacts
from ..output.export import export_urdf
from ..planning.contact_campaign import Campaign, contact_campaign
from ..planning.contact_plans import ContactTargets
from ..planning.contact_rehearsal import rehearse
from ..planning.simulate import random_errors
from .inputs import input_files, load_robot, robot_layout


def run_contact_simulate(args: argparse.Namespace) -> int:
    outputs = [args.output, args.truth_out, args.validation_out, args.contacts_out]
    refuse_overwriting_inputs(outputs, input_files(args, "robot", "configurations", "plan"))
    if args.configurations or args.plan:
        return _rehearsal(args)
    if args.validation_poses and not args.validation_out:
        raise ModcalError("--validation-poses needs --validation-out FILE")
    model = load_robot(args)
    rng = np.random.default_rng(args.seed)
    layout = robot_layout(args, model, offsets=args.offset_mrad > 0)
    errors = random_errors(
        layout, rng, args.error_mm * 1e-3, args.error_mrad * 1e-3, args.offset_mrad * 1e-3
    )
    truth = apply_errors(model, errors)
    held = args.validation_poses or 0
    campaign = Campaign(
        args.contacts,
        args.targets,
        args.poses + held,
        args.noise_mm * 1e-3,
        args.noise_mrad * 1e-3,
        tool_point(args.marker),
    )
    contacts, targets = contact_campaign(truth, campaign, rng)
    fitted, held_out = _split(contacts, args.poses, held)
    texts = [(args.output, contacts_text(fitted))]
    if held_out is not None:
        texts.append((args.validation_out, contacts_text(held_out)))
    if args.truth_out:
        texts.append((args.truth_out, export_urdf(model, truth, layout)))
    if args.contacts_out:
        markers = {frame: list(campaign.marker) for frame in model.frames}
        truth_targets = {**targets, "marker": markers}
        texts.append((args.contacts_out, json.dumps(truth_targets, indent=2) + "\n"))
    write_all_atomic(texts)
    print(
        f"simulated {len(fitted)} {args.contacts} contacts of {', '.join(model.frames)} on "
        f"{model.name} ({args.targets} target(s) each, {layout.size} error parameters)"
    )
    print("wrote " + ", ".join(path for path, _ in texts))
    return 0


def _rehearsal(args: argparse.Namespace) -> int:
    """``--configurations TOUCHES.csv --plan PLAN.json``: the planned touches made by a true
    robot drawn as for ``--poses``."""
    if not (args.configurations and args.plan):
        raise ModcalError(
            "rehearsing a plan of touches needs both --configurations TOUCHES.csv and --plan "
            "PLAN.json (select-poses --contacts writes them)"
        )
    if args.validation_poses:
        raise ModcalError("--validation-poses: a rehearsal makes the planned touches only")
    try:
        with open(args.plan, encoding="utf-8") as handle:
            plan = json.load(handle)
        targets = ContactTargets.from_dict(plan["targets"])
        planned_marker = plan.get("marker", [0.0, 0.0, 0.0])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ModcalError(
            f"--plan {args.plan}: not a select-poses --contacts report ({err})"
        ) from None
    if targets.kind != args.contacts:
        raise ModcalError(f"--plan {args.plan} plans {targets.kind} touches, not {args.contacts}")
    model = load_robot(args)
    touches = read_contacts(args.configurations)
    rng = np.random.default_rng(args.seed)
    layout = robot_layout(args, model, offsets=args.offset_mrad > 0)
    errors = random_errors(
        layout, rng, args.error_mm * 1e-3, args.error_mrad * 1e-3, args.offset_mrad * 1e-3
    )
    truth = apply_errors(model, errors)
    marker = np.array(tool_point(args.marker) if args.marker else planned_marker, float)
    noise = (args.noise_mm * 1e-3, args.noise_mrad * 1e-3)
    made = rehearse(truth, touches, targets, marker, noise, rng)
    texts = [(args.output, contacts_text(made))]
    if args.truth_out:
        texts.append((args.truth_out, export_urdf(model, truth, layout)))
    if args.contacts_out:
        truth_targets = {**targets.as_dict(), "marker": {model.frames[0]: marker.tolist()}}
        texts.append((args.contacts_out, json.dumps(truth_targets, indent=2) + "\n"))
    write_all_atomic(texts)
    print(f"rehearsed {len(made)} planned {args.contacts} touches on a true {model.name}")
    print("wrote " + ", ".join(path for path, _ in texts))
    return 0


def _split(contacts, fitted: int, held: int):
    """The first ``fitted`` touches of each target (pairs: pairs) and the rest (None without)."""
    if not held:
        return contacts, None
    per_target: dict[str, list[int]] = {}
    for row, target in enumerate(contacts.targets):
        per_target.setdefault(target.split(".")[0], []).append(row)
    unit = 2 if contacts.kinds[0] == "distance" else 1
    keep = [r for rows in per_target.values() for r in rows[: fitted * unit]]
    rest = [r for rows in per_target.values() for r in rows[fitted * unit :]]
    return contacts.subset(keep), contacts.subset(rest)


def tool_point(text: str | None) -> tuple[float, float, float]:
    if text is None:
        return (0.0, 0.0, 0.0)
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not np.all(np.isfinite(values)):
        raise ModcalError(f"--marker {text!r}: give three numbers X,Y,Z [m]")
    return values
