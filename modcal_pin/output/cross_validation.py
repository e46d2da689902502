"""K-fold cross-validation of a calibration: how well it predicts data it never saw, over many
splits.

The data's configurations (a file row with several markers is one configuration) are shuffled
``repeats`` times by one random generator seeded with ``seed``, and each shuffle is cut into
``folds`` nearly equal folds. Each fold is held out once: the calibration is fitted on the other
folds, registration included, and the held-out fold is scored through that fit's own
registration. Every fit gets the same options. A fit that fails is kept as a failure with its
message; the summary counts it and leaves it out of the figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..engine.diagnostics import ErrorStats, evaluate
from ..engine.identify import IdentifyOptions, Problem, identify
from ..exceptions import InvalidValueError, ModcalError, counted
from ..measurements.measurement_set import MeasurementSet
from .origin_changes import origin_changes


@dataclass(frozen=True)
class FoldResult:
    """One fit of a cross-validation: its repeat and fold, the configurations fitted and held out,
    the held-out figures and the largest joint-origin change [m, rad] (None when it failed, with
    ``error`` its message); ``misfit`` when the fit was judged no calibration."""

    repeat: int
    fold: int
    n_fit: int
    n_held_out: int
    held_out: ErrorStats | None
    largest_change_m: float | None
    largest_change_rad: float | None
    misfit: bool = False
    error: str | None = None

    def as_dict(self) -> dict:
        return {
            "repeat": self.repeat,
            "fold": self.fold,
            "n_fit": self.n_fit,
            "n_held_out": self.n_held_out,
            "held_out": None if self.held_out is None else self.held_out.as_dict(),
            "largest_change_m": self.largest_change_m,
            "largest_change_rad": self.largest_change_rad,
            "misfit": self.misfit,
            "error": self.error,
        }


def _spread(values: list[float]) -> dict | None:
    if not values:
        return None
    a = np.array(values)
    return {
        "mean": float(a.mean()),
        "std": float(a.std()),
        "min": float(a.min()),
        "max": float(a.max()),
    }


@dataclass(frozen=True)
class CrossValidation:
    """The fits of a cross-validation and their summary."""

    folds: int
    repeats: int
    seed: int
    n_configurations: int
    fits: tuple[FoldResult, ...]

    def summary(self) -> dict:
        """Mean, std, min and max over the fits that succeeded: held-out RMS position [m] and
        orientation [rad] (pose data), largest origin change [m, rad]; and the failures."""
        held = [f.held_out for f in self.fits if f.held_out is not None]
        orientation = [s.rms_orientation_rad for s in held if s.rms_orientation_rad is not None]
        return {
            "held_out_rms_position_m": _spread([s.rms_position_m for s in held]),
            "held_out_rms_orientation_rad": _spread(orientation),
            "largest_origin_change_m": _spread(
                [f.largest_change_m for f in self.fits if f.largest_change_m is not None]
            ),
            "largest_origin_change_rad": _spread(
                [f.largest_change_rad for f in self.fits if f.largest_change_rad is not None]
            ),
            "n_fits": len(self.fits),
            "n_failed": len(self.fits) - len(held),
            "n_misfit": sum(f.misfit for f in self.fits),
        }

    def as_dict(self) -> dict:
        return {
            "folds": self.folds,
            "repeats": self.repeats,
            "seed": self.seed,
            "n_configurations": self.n_configurations,
            "summary": self.summary(),
            "fits": [f.as_dict() for f in self.fits],
        }


def configurations_of(data: MeasurementSet) -> tuple[np.ndarray, int]:
    """Each row's configuration index (rows with the same joint values share one) and their
    count."""
    _, index = np.unique(np.round(data.joint_values, 12), axis=0, return_inverse=True)
    index = np.asarray(index).reshape(-1)
    return index, int(index.max()) + 1 if index.size else 0


def check_folds(n_configurations: int, folds: int, repeats: int, rows_needed: int) -> None:
    """One-line errors for folds and repeats the data cannot support. ``rows_needed``: the fewest
    configurations a fit needs (more equations than identifiable parameters)."""
    if not (isinstance(folds, int) and folds >= 2):
        raise InvalidValueError(f"folds = {folds!r}; it must be an integer >= 2")
    if not (isinstance(repeats, int) and repeats >= 1):
        raise InvalidValueError(f"repeats = {repeats!r}; it must be an integer >= 1")
    if n_configurations < folds:
        raise InvalidValueError(
            f"folds = {folds}: the data have only {counted(n_configurations, 'configuration')}, "
            f"fewer than the folds; give at most {n_configurations}"
        )
    smallest_fit = n_configurations - math.ceil(n_configurations / folds)
    if smallest_fit < rows_needed:
        raise InvalidValueError(
            f"folds = {folds} leaves fits of {smallest_fit} configurations, fewer than the "
            f"{rows_needed} a fit of these data needs; use more folds"
        )


def _largest_change(result) -> tuple[float, float]:
    changes = origin_changes(result) if result.fit.calibrated.rigid else ()
    return (
        max((c.translation_m for c in changes), default=0.0),
        max((c.rotation_rad for c in changes), default=0.0),
    )


def cross_validate(
    problem: Problem,
    options: IdentifyOptions | None = None,
    *,
    folds: int = 5,
    repeats: int = 1,
    seed: int = 0,
) -> CrossValidation:
    """``folds``-fold cross-validation of ``problem`` repeated ``repeats`` times (the module's
    docstring says how): every fit is the problem on the other folds' data, with ``options``. One
    fit on all the data first tells how many configurations a fit needs."""
    if not isinstance(problem, Problem):
        raise InvalidValueError(
            f"cross_validate needs a Problem (model, data, layout, ...); got a "
            f"{type(problem).__name__}"
        )
    options = options or IdentifyOptions()
    index, n = configurations_of(problem.data)
    whole = identify(problem, options)
    per_configuration = max(whole.statistics.n_equations // max(n, 1), 1)
    check_folds(n, folds, repeats, whole.statistics.n_identifiable // per_configuration + 1)
    rng = np.random.default_rng(seed)
    fits = []
    for repeat in range(repeats):
        for fold, held in enumerate(np.array_split(rng.permutation(n), folds)):
            fits.append(_fold(problem, options, np.isin(index, held), (repeat, fold)))
    return CrossValidation(folds, repeats, seed, n, tuple(fits))


def _fold(
    problem: Problem, options: IdentifyOptions, held_rows: np.ndarray, where: tuple[int, int]
) -> FoldResult:
    """The fit of ``problem`` without the rows ``held_rows`` (bool per row), scored on them through
    its own registration; ``where`` is (repeat, fold). A fit that fails is kept with its message."""
    data = problem.data
    fit, held_out = (
        data.subset(np.flatnonzero(~held_rows)),
        data.subset(np.flatnonzero(held_rows)),
    )
    _, n_fit = configurations_of(fit)
    _, n_held = configurations_of(held_out)
    try:
        result = identify(replace(problem, data=fit), options)
    except ModcalError as err:
        return FoldResult(*where, n_fit, n_held, None, None, None, error=str(err))
    stats = evaluate(
        result.fit.calibrated,
        result.fit.bent(held_out),
        result.measure,
        result.registration.fitted,
    )
    return FoldResult(
        *where,
        n_fit,
        n_held,
        stats,
        *_largest_change(result),
        misfit=result.validation.misfit.gross,
    )
