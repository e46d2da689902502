"""Planning a calibration: which poses to measure and what accuracy they will buy.

:func:`plan_poses` draws candidates within the workspace, picks ``k`` of them
(:mod:`modcal_pin.planning.pose_selection`), and predicts the accuracy after calibration from the
covariance of the linearised experiment (:mod:`modcal_pin.planning.design`) at the given noise
levels; :func:`score_poses` gives the same figures for configurations chosen elsewhere. Both use
the error layout and registration that ``calibrate`` will use, so the figures are the
calibration's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..engine.defaults import DEFAULT_MAX_STD
from ..engine.error_model import ErrorLayout
from ..engine.observability import Observability
from ..exceptions import InvalidValueError
from ..robot.collisions import Closest, CollisionRule, SelfCollisions
from ..robot.model import KinematicModel
from .candidates import Workspace, draw_candidates
from .design import Experiment, ExperimentDesign, PredictedAccuracy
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
    random sets of the same size by the criterion; ``table`` {k: figures} for other set sizes;
    ``self_collision`` the check every random configuration passed (None: none was made)."""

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
    self_collision: SelfCollisions | None = None


@dataclass(frozen=True)
class PoseScore:
    """:func:`score_poses`'s answer: the set's ``figures``, its ``design``, the ``self_collision``
    check (None: none was made) and ``colliding`` {row (0-based): its closest pair} for the rows
    in contact or closer than the clearance."""

    figures: SetFigures
    design: ExperimentDesign
    self_collision: SelfCollisions | None
    colliding: dict[int, Closest]


@dataclass(frozen=True)
class PlanOptions:
    """How :func:`plan_poses` chooses: ``n_candidates`` drawn in the ``workspace`` (None: the joint
    limits), picked by ``criterion`` (O1-O5, D or I) after the configurations ``keep`` (K0, J) [rad,
    m] already measured; ``max_std`` calibrate's rule
    (:data:`~modcal_pin.engine.defaults.DEFAULT_MAX_STD`), judged at the experiment's stated noise;
    ``table`` the other set sizes to report; ``self_collision`` how the robot's collision
    geometry is checked (:class:`~modcal_pin.robot.collisions.CollisionRule`: clearance, SRDF;
    None: not checked): every random configuration drawn is clear of the robot itself.
    :func:`score_poses` uses the ``workspace``, ``max_std`` and ``self_collision``."""

    n_candidates: int = 2000
    criterion: str = "I"
    keep: np.ndarray | None = None
    workspace: Workspace | None = None
    max_std: float = DEFAULT_MAX_STD
    table: tuple[int, ...] = (10, 15, 20, 30, 50)
    self_collision: CollisionRule | None = field(default_factory=CollisionRule)

    def __post_init__(self) -> None:
        if self.criterion not in SELECTION_CRITERIA:
            raise InvalidValueError(f"criterion {self.criterion!r}; allowed: {SELECTION_CRITERIA}")
        n = self.n_candidates
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise InvalidValueError(f"n_candidates = {n!r}; it must be an integer >= 1")
        rule = self.self_collision
        if rule is not None and not isinstance(rule, CollisionRule):
            raise InvalidValueError(
                f"self_collision = {rule!r}; give a CollisionRule, or None for no check"
            )

    def collisions(self, model: KinematicModel) -> SelfCollisions | None:
        """The self-collision check of ``model`` these options ask for (None: none, or no
        collision geometry, which is logged as a warning)."""
        if self.self_collision is None:
            return None
        return SelfCollisions.of(model, self.self_collision)


def plan_poses(
    model: KinematicModel,
    layout: ErrorLayout,
    k: int,
    rng: np.random.Generator,
    experiment: Experiment | None = None,
    options: PlanOptions | None = None,
) -> PosePlan:
    """Choose ``k`` configurations of ``model`` to measure as ``options`` say
    (:class:`PlanOptions`), for the calibration ``experiment`` (:class:`Experiment`: what is
    measured, the noise per axis [m, rad], the registration; default: poses)."""
    options = PlanOptions() if options is None else options
    n_candidates = options.n_candidates
    if not (isinstance(k, (int, np.integer)) and 1 <= k <= n_candidates):
        raise InvalidValueError(
            f"k = {k!r}; it must be an integer from 1 to n_candidates = {n_candidates}"
        )
    started = time.perf_counter()
    kept = (
        np.empty((0, model.n_joints)) if options.keep is None else model.check_values(options.keep)
    )
    collisions = options.collisions(model)
    candidates = draw_candidates(model, n_candidates, rng, options.workspace, collisions)
    average_over = draw_candidates(model, PREDICTION_POSES, rng, options.workspace, collisions)
    design = ExperimentDesign(model, layout, np.vstack([candidates, kept]), experiment)
    candidate_rows, kept_rows, weights = (
        design.rows(candidates),
        design.rows(kept) if len(kept) else None,
        design.prediction_weights(average_over),
    )

    def figures(rows: np.ndarray) -> SetFigures:
        rows = rows if kept_rows is None else np.concatenate([kept_rows, rows])
        return SetFigures(
            design.observability(rows), design.predicted_accuracy(rows, weights, options.max_std)
        )

    selector = Selector(
        candidate_rows, design.n_registration, options.criterion, weights[0], kept_rows
    )
    selection = selector.select(k)
    elapsed = time.perf_counter() - started
    best = _best_random_set(selector, n_candidates, k, rng)
    sizes = sorted({int(s) for s in options.table if 1 <= s <= n_candidates and s != k})
    return PosePlan(
        values=candidates[selection.chosen],
        selection=selection,
        chosen=figures(candidate_rows[selection.chosen]),
        random_best=figures(candidate_rows[best]),
        table={s: figures(candidate_rows[selector.select(s).chosen]) for s in sizes},
        n_candidates=n_candidates,
        n_kept=len(kept),
        dimension=design.dimension,
        n_registration=design.n_registration,
        time_s=elapsed,
        self_collision=collisions,
    )


def _best_random_set(
    selector: Selector, n_candidates: int, k: int, rng: np.random.Generator
) -> np.ndarray:
    """The best of ``RANDOM_SETS`` random sets of ``k`` candidates by the selector's criterion."""
    draws = np.array([rng.choice(n_candidates, k, replace=False) for _ in range(RANDOM_SETS)])
    M = np.stack([selector.information(d) for d in draws])
    return draws[int(np.argmax(selector.scores(M)))]


def score_poses(
    model: KinematicModel,
    layout: ErrorLayout,
    values: np.ndarray,
    rng: np.random.Generator,
    experiment: Experiment | None = None,
    options: PlanOptions | None = None,
) -> PoseScore:
    """Observability and predicted accuracy of calibrating on the configurations ``values`` (N, J)
    in the ``experiment``, and which of them collide with the robot itself; of the ``options``, the
    ``workspace``, ``max_std`` and ``self_collision`` apply. The identifiable subspace is that of
    ``SCORING_POOL`` random configurations and ``values``, so a set that misses a direction scores
    0 (and predicts nothing)."""
    options = PlanOptions() if options is None else options
    values = model.check_values(values)
    collisions = options.collisions(model)
    pool = np.vstack(
        [draw_candidates(model, SCORING_POOL, rng, options.workspace, collisions), values]
    )
    design = ExperimentDesign(model, layout, pool, experiment)
    average_over = draw_candidates(model, PREDICTION_POSES, rng, options.workspace, collisions)
    weights = design.prediction_weights(average_over)
    rows = design.rows(values)
    figures = SetFigures(
        design.observability(rows), design.predicted_accuracy(rows, weights, options.max_std)
    )
    colliding: dict[int, Closest] = {}
    if collisions is not None:
        bad = np.flatnonzero(collisions.colliding(values))
        closest = collisions.closest(values[bad])
        colliding = {int(r): c for r, c in zip(bad, closest) if c is not None}
    return PoseScore(figures, design, collisions, colliding)
