"""The fitting flags that calibrate, cross-validate and calibrate-kit share: their grammar and the
options they make (the library's :class:`IdentifyOptions` defaults, so both give the same fit)."""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING

from ..engine.defaults import (
    CONTACT_MAX_STD,
    DEFAULT_MAX_STD,
    DEFAULT_TOLERANCE_M,
    DEFAULT_TOLERANCE_RAD,
)
from ..exceptions import ModcalError

if TYPE_CHECKING:  # imported where used: the grammar (modcal --help) needs no numpy
    from ..engine.identify import CalibrationResult, IdentifyOptions
    from ..engine.priors import Tolerances

log = logging.getLogger("modcal_pin.cli")
MAX_STD_HELP = (
    "leave at nominal the directions the data determine no better than S (m or rad, at the noise "
    f"the residuals show; default {DEFAULT_MAX_STD:g}, {CONTACT_MAX_STD:g} for contacts; 0 keeps "
    "every numerically identifiable one)"
)


def add_fit_arguments(parser: argparse.ArgumentParser) -> None:
    """Error model, noise, prior and solver flags of a robot's identification."""
    parser.add_argument(
        "--model",
        choices=("6", "7"),
        default="6",
        help="6: a twist per joint placement; 7: plus a joint offset (default 6)",
    )
    add_solver_arguments(parser)
    parser.add_argument(
        "--accept-misfit",
        action="store_true",
        help="write the outputs even when the fit is no calibration (residuals tens of times the "
        "noise, corrections far beyond the tolerances), with the warning",
    )


def add_solver_arguments(parser: argparse.ArgumentParser) -> None:
    """Noise, prior and solver flags: what robots and kits share (:class:`IdentifyOptions`)."""
    parser.add_argument(
        "--noise-mm",
        type=float,
        default=None,
        metavar="S",
        help="position noise std per axis in mm, which weights the residuals (default: estimated "
        "from the residuals, per marker)",
    )
    parser.add_argument(
        "--noise-mrad",
        type=float,
        default=None,
        metavar="S",
        help="orientation noise std per axis in mrad (default: estimated from the residuals)",
    )
    add_tolerance_arguments(parser)
    parser.add_argument(
        "--no-prior",
        action="store_true",
        help="plain least squares: no prior, the data alone decide (tolerances still judge "
        "the corrections)",
    )
    parser.add_argument(
        "--max-iterations", type=int, default=50, metavar="N", help="iteration limit (default 50)"
    )
    parser.add_argument("--max-std", type=float, default=None, metavar="S", help=MAX_STD_HELP)
    parser.add_argument(
        "--loss",
        choices=("linear", "huber", "soft_l1", "cauchy"),
        default="linear",
        help="robust loss against outliers (default linear least squares)",
    )
    parser.add_argument(
        "--damping",
        choices=("none", "lm"),
        default="none",
        help="Levenberg-Marquardt damping of the steps (default none)",
    )


def add_tolerance_arguments(parser: argparse.ArgumentParser) -> None:
    """The tolerances: a Gaussian prior at the nominal (and, for a kit, what it does not know)."""
    prior = parser.add_argument_group("tolerances (a Gaussian prior at the nominal robot)")
    prior.add_argument(
        "--tolerance-mm",
        type=float,
        default=DEFAULT_TOLERANCE_M * 1e3,
        metavar="T",
        help="std of every joint origin's translation errors (and prismatic offsets) in mm "
        "(default %(default)g)",
    )
    prior.add_argument(
        "--tolerance-mrad",
        type=float,
        default=DEFAULT_TOLERANCE_RAD * 1e3,
        metavar="R",
        help="std of every joint origin's rotation errors (and revolute offsets) in mrad "
        "(default %(default)g)",
    )
    prior.add_argument(
        "--tolerances",
        metavar="FILE.yaml",
        help="per-joint tolerances: {default: {mm, mrad}, joints: {PATTERN: {mm, mrad}}} "
        "(shell patterns over URDF joint names; the first match wins)",
    )


def tolerances(args: argparse.Namespace) -> Tolerances:
    """The tolerances the flags state: ``--tolerance-mm/-mrad``, then a ``--tolerances`` file over
    them."""
    from ..engine.priors import Tolerances, read_tolerances

    flags = Tolerances(args.tolerance_mm * 1e-3, args.tolerance_mrad * 1e-3)
    return read_tolerances(args.tolerances, flags) if args.tolerances else flags


def identify_options(args: argparse.Namespace, max_std: float = DEFAULT_MAX_STD) -> IdentifyOptions:
    """The :class:`IdentifyOptions` of the fitting flags (``max_std`` unless ``--max-std``)."""
    from ..engine.identify import IdentifyOptions

    return IdentifyOptions(
        noise_m=None if args.noise_mm is None else args.noise_mm * 1e-3,
        noise_rad=None if args.noise_mrad is None else args.noise_mrad * 1e-3,
        max_iterations=args.max_iterations,
        loss=args.loss,
        damping=args.damping,
        max_std=max_std if args.max_std is None else args.max_std,
        tolerances=tolerances(args),
        prior=not args.no_prior,
    )


def refuse_misfit(result: CalibrationResult, accept: bool) -> None:
    """A ModcalError (nothing written) when the fit is no calibration, unless ``accept``: then a
    warning."""
    if not result.validation.misfit.gross:
        return
    findings = "; ".join(result.validation.misfit.findings)
    if not accept:
        raise ModcalError(
            f"the fit is no calibration, so nothing was written: {findings}; --accept-misfit "
            "writes it anyway"
        )
    log.warning("the fit is no calibration (written because of --accept-misfit): %s", findings)


def noise_line(result: CalibrationResult) -> str | None:
    """``noise estimated per axis: position 0.35 mm, orientation 1.2 mrad`` (None when all was
    given)."""
    estimated = result.statistics.noise.get("estimated", {})
    if not estimated:
        return None
    parts = [
        f"{name} {value * 1e3:.4g} {'mm' if name.startswith('position') else 'mrad'}"
        for name, value in estimated.items()
    ]
    return "noise estimated from the residuals, per axis: " + ", ".join(parts)


def print_breakdown(section: str, parts: dict) -> None:
    """Per-frame and per-marker RMS lines, where there is more than one frame or any marker."""
    for kind, label in (("per_frame", "frame"), ("per_marker", "marker")):
        entries = parts.get(kind, {})
        if len(entries) < 2:
            continue
        for key, figures in entries.items():
            before, after = figures["before"], figures["after"]
            print(
                f"  {section} {label} {key}: RMS position error "
                f"{before['rms_position_m'] * 1e3:.4f} mm -> "
                f"{after['rms_position_m'] * 1e3:.4f} mm ({after['n']} rows)"
            )
