"""Planning a calibration: which poses to measure and what accuracy they will buy.

:func:`plan_poses` draws candidates within the workspace, picks ``k`` of them
(:mod:`modcal_pin.planning.pose_selection`), and predicts the accuracy after calibration from the
covariance of the linearised experiment (:mod:`modcal_pin.planning.design`) at the given noise levels;
:func:`score_poses` gives the same figures for configurations chosen elsewhere. Both use the error
layout and registration that ``calibrate`` will use, so the figures are the calibration's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..engine.error_model import ErrorLayout
from ..engine.observability import Observability
from ..exceptions import InvalidValueError
from ..robot.model import KinematicModel
from .candidates import Workspace, draw_candidates
from .design import ExperimentDesign, PredictedAccuracy
from .pose_selection import SELECTION_CRITERIA, Selection, Selector

RANDOM_SETS = 100  # random sets of the same size scored for the comparison
PREDICTION_POSES = 1000  # random configurations the predicted model error is averaged over
SCORING_POOL = 2000  # random configurations that define the identifiable subspace when scoring


@dataclass(frozen=True)
class SetFigures:
    """A set's observability indices and predicted accuracy."""

    observability: Observability
    predicted: PredictedAccuracy

    def as_dict(self) -> dict:
        return {
            "observability": self.observability.as_dict(),
            "predicted": self.predicted.as_dict(),
        }


@dataclass(frozen=True)
class PosePlan:
    """``values`` (k, J): the chosen configurations [rad, m], in the order picked; ``chosen`` the
    set's figures (kept poses included), ``random_best`` those of the best of ``RANDOM_SETS``
    random sets of the same size by the criterion; ``table`` {k: figures} for other set sizes."""

    values: np.ndarray
    selection: Selection
    chosen: SetFigures
    random_best: SetFigures
    table: dict[int, SetFigures]
    n_candidates: int
    n_kept: int
    dimension: int
    n_registration: int
    time_s: float


def _design(
    model, layout, pool, measure, noise_m, noise_rad, known_base, known_marker
) -> ExperimentDesign:
    return ExperimentDesign(
        model,
        layout,
        pool,
        measure,
        noise_m=noise_m,
        noise_rad=noise_rad,
        known_base=known_base,
        known_marker=known_marker,
    )


def plan_poses(
    model: KinematicModel,
    layout: ErrorLayout,
    k: int,
    rng: np.random.Generator,
    *,
    n_candidates: int = 2000,
    criterion: str = "I",
    measure: str = "pose",
    noise_m: float = 5e-5,
    noise_rad: float = 1e-4,
    known_base: bool = False,
    known_marker: bool = False,
    keep=None,
    workspace: Workspace | None = None,
    max_std: float = 0.05,
    table=(10, 15, 20, 30, 50),
) -> PosePlan:
    """Choose ``k`` configurations of ``model`` to measure, out of ``n_candidates`` drawn in the
    ``workspace``, by ``criterion`` (O1-O5, D or I), after the configurations ``keep`` (K0, J)
    already measured. Noise levels are per axis [m, rad]; ``max_std`` as for calibrate."""
    if criterion not in SELECTION_CRITERIA:
        raise InvalidValueError(f"criterion {criterion!r}; allowed: {SELECTION_CRITERIA}")
    if not (isinstance(n_candidates, (int, np.integer)) and n_candidates >= 1):
        raise InvalidValueError(f"n_candidates = {n_candidates!r}; it must be an integer >= 1")
    if not (isinstance(k, (int, np.integer)) and 1 <= k <= n_candidates):
        raise InvalidValueError(
            f"k = {k!r}; it must be an integer from 1 to n_candidates = {n_candidates}"
        )
    started = time.perf_counter()
    kept = np.empty((0, model.n_joints)) if keep is None else model.check_values(keep)
    candidates = draw_candidates(model, n_candidates, rng, workspace)
    average_over = draw_candidates(model, PREDICTION_POSES, rng, workspace)
    design = _design(
        model,
        layout,
        np.vstack([candidates, kept]),
        measure,
        noise_m,
        noise_rad,
        known_base,
        known_marker,
    )
    G, G_kept, weights = (
        design.rows(candidates),
        design.rows(kept) if len(kept) else None,
        design.prediction_weights(average_over),
    )

    def figures(rows: np.ndarray) -> SetFigures:
        rows = rows if G_kept is None else np.concatenate([G_kept, rows])
        return SetFigures(
            design.observability(rows), design.predicted_accuracy(rows, weights, max_std)
        )

    selector = Selector(G, design.n_registration, criterion, weights[0], G_kept)
    selection = selector.select(k)
    elapsed = time.perf_counter() - started
    draws = np.array([rng.choice(n_candidates, k, replace=False) for _ in range(RANDOM_SETS)])
    M = np.stack([selector.information(d) for d in draws])
    best = draws[int(np.argmax(selector.scores(M)))]
    sizes = sorted({int(s) for s in table if 1 <= s <= n_candidates and s != k})
    return PosePlan(
        values=candidates[selection.chosen],
        selection=selection,
        chosen=figures(G[selection.chosen]),
        random_best=figures(G[best]),
        table={s: figures(G[selector.select(s).chosen]) for s in sizes},
        n_candidates=n_candidates,
        n_kept=len(kept),
        dimension=design.dimension,
        n_registration=design.n_registration,
        time_s=elapsed,
    )


def score_poses(
    model: KinematicModel,
    layout: ErrorLayout,
    values,
    rng: np.random.Generator,
    *,
    measure: str = "pose",
    noise_m: float = 5e-5,
    noise_rad: float = 1e-4,
    known_base: bool = False,
    known_marker: bool = False,
    workspace: Workspace | None = None,
    max_std: float = 0.05,
) -> tuple[SetFigures, ExperimentDesign]:
    """Observability and predicted accuracy of calibrating on the configurations ``values`` (N, J).
    The identifiable subspace is that of ``SCORING_POOL`` random configurations and ``values``, so a
    set that misses a direction scores 0 (and predicts nothing)."""
    values = model.check_values(values)
    pool = np.vstack([draw_candidates(model, SCORING_POOL, rng, workspace), values])
    design = _design(model, layout, pool, measure, noise_m, noise_rad, known_base, known_marker)
    weights = design.prediction_weights(draw_candidates(model, PREDICTION_POSES, rng, workspace))
    rows = design.rows(values)
    return SetFigures(
        design.observability(rows), design.predicted_accuracy(rows, weights, max_std)
    ), design
