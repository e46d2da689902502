"""Planning a calibration from contacts: which touches to make, and what they will identify.

:func:`plan_contacts` finds candidate touches of the targets (planes, points or ballbar pairs) by
inverse kinematics on the NOMINAL robot (:mod:`modcal_pin.planning.contact_simulation`), keeps
those clear of the robot itself, and picks ``k`` of them by the directions they identify first and
the predicted accuracy second (:mod:`modcal_pin.planning.contact_selection`);
:func:`score_contacts` gives the same figures for touches planned elsewhere. The figures assume
the calibration ``calibrate`` makes of a contact file: the same error layout, the tool point
estimated unless known, the targets estimated unless given, ``max_std`` at the stated noise.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from ..engine.contact_parameterisation import KnownTargets
from ..engine.defaults import CONTACT_MAX_STD
from ..engine.diagnostics import Combination, null_space_combinations
from ..engine.error_model import ErrorLayout
from ..engine.fitting import single_threaded_blas
from ..exceptions import InvalidValueError, ModcalError
from ..measurements.contacts import ContactSet
from ..measurements.probe import random_configurations
from ..robot.collisions import Closest, CollisionRule, SelfCollisions
from ..robot.model import KinematicModel
from .contact_design import ContactDesign, ContactPrediction
from .contact_selection import CONTACT_CRITERIA, ContactSelection, ContactSelector
from .contact_simulation import (
    Plane,
    distance_pairs,
    plane_contacts_near,
    point_contacts_near,
    random_plane,
    random_point,
)

log = logging.getLogger(__name__)

KINDS = ("plane", "flush", "point", "distance")
POINT_TOUCHES = 3  # a fixed point needs at least this many touches
RANDOM_SETS = 20  # random sets of the same size predicted for the comparison
ROUNDS = 6  # batches of IK starts per target before it counts as out of reach


@dataclass(frozen=True)
class ContactTargets:
    """What the touches aim at, in the chain's base frame: ``kind`` (:data:`KINDS`), ``planes``
    {name: :class:`~modcal_pin.planning.contact_simulation.Plane`} (plane, flush), ``points``
    {name: (3,) m} (point), ``length_m`` the ballbar's length (distance), ``axis`` the flush
    touches' tool axis along the normal; ``known``: calibrate will be given them (``--plane``,
    ``--point``), else it estimates them."""

    kind: str
    planes: dict = field(default_factory=dict)
    points: dict = field(default_factory=dict)
    length_m: float | None = None
    axis: str = "-z"
    known: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InvalidValueError(f"contact kind {self.kind!r}; allowed: {KINDS}")
        wanted = {"plane": self.planes, "flush": self.planes, "point": self.points}
        if self.kind in wanted and not wanted[self.kind]:
            raise InvalidValueError(f"{self.kind} touches need at least one target")
        if self.kind == "distance" and not (
            self.length_m is not None and np.isfinite(self.length_m) and self.length_m > 0
        ):
            raise InvalidValueError(
                f"distance touches need the ballbar's length > 0 m; got {self.length_m!r}"
            )

    def known_targets(self) -> KnownTargets:
        """The targets as calibrate's known planes and points (none when estimated)."""
        if not self.known:
            return KnownTargets({}, {})
        planes = {n: (p.normal, p.offset) for n, p in self.planes.items()}
        return KnownTargets(planes, {n: np.asarray(p, float) for n, p in self.points.items()})

    @classmethod
    def from_dict(cls, entry: dict) -> ContactTargets:
        """The targets of :meth:`as_dict` (a ``select-poses --contacts`` report's ``targets``)."""
        try:
            planes = {
                n: Plane(np.array(p["normal"], float), float(p["offset_m"]))
                for n, p in (entry.get("planes") or {}).items()
            }
            points = {n: np.array(p["xyz"], float) for n, p in (entry.get("points") or {}).items()}
            return cls(
                entry["kind"],
                planes,
                points,
                entry.get("length_m"),
                entry.get("axis") or "-z",
                bool(entry.get("known", False)),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise InvalidValueError(f"targets {entry!r}: not a plan's targets ({err})") from None

    def as_dict(self) -> dict:
        return {
            "kind": self.kind,
            "known": self.known,
            "planes": {
                n: {"normal": p.normal.tolist(), "offset_m": p.offset}
                for n, p in self.planes.items()
            },
            "points": {n: {"xyz": np.asarray(p, float).tolist()} for n, p in self.points.items()},
            "length_m": self.length_m,
            "axis": self.axis if self.kind == "flush" else None,
        }


def drawn_targets(
    model: KinematicModel,
    kind: str,
    n: int,
    rng: np.random.Generator,
    marker: np.ndarray,
) -> ContactTargets:
    """``n`` random planes (``P1``...) facing the tool, or points (``S1``...) inside the
    workspace, as ``simulate --contacts`` draws them (unknown to the calibration)."""
    if kind in ("plane", "flush"):
        planes = {f"P{k}": random_plane(model, rng, marker) for k in range(1, n + 1)}
        return ContactTargets(kind, planes=planes)
    if kind == "point":
        return ContactTargets(
            kind, points={f"S{k}": random_point(model, rng, marker) for k in range(1, n + 1)}
        )
    raise InvalidValueError(f"targets are drawn for planes and points, not {kind!r}")


@dataclass(frozen=True)
class ContactPlanOptions:
    """How touches are planned: ``n_candidates`` touches found (shared among the targets; pairs
    for distances), chosen by ``criterion`` (:data:`~modcal_pin.planning.contact_selection.
    CONTACT_CRITERIA`) under calibrate's ``max_std``; ``noise`` (m, rad) the contact noise;
    ``known_marker``: the tool point is the frame's origin, else estimated (nominally at
    ``marker`` (3,) m in the measured frame); ``self_collision`` the check of every candidate
    (None: none)."""

    n_candidates: int = 600
    criterion: str = "D"
    max_std: float = CONTACT_MAX_STD
    noise: tuple[float, float] = (2e-5, 1e-4)
    known_marker: bool = False
    marker: tuple[float, float, float] = (0.0, 0.0, 0.0)
    self_collision: CollisionRule | None = field(default_factory=CollisionRule)

    def __post_init__(self) -> None:
        if self.criterion not in CONTACT_CRITERIA:
            raise InvalidValueError(f"criterion {self.criterion!r}; allowed: {CONTACT_CRITERIA}")
        if self.known_marker and np.any(np.asarray(self.marker) != 0):
            raise InvalidValueError(
                "a known marker is the measured frame's origin; a tool point elsewhere is "
                "estimated (drop known_marker)"
            )

    def design(
        self, model: KinematicModel, pool: ContactSet, layout: ErrorLayout, targets: KnownTargets
    ) -> ContactDesign:
        tool = (self.known_marker, np.asarray(self.marker, float), targets)
        return ContactDesign(model, pool, layout, tool, self.noise, self.max_std)


@dataclass(frozen=True)
class ContactPlan:
    """:func:`plan_contacts`'s answer: the chosen ``touches`` (a contact set a lab can make), the
    ``selection``, its ``predicted`` figures and those of ``random_median`` (the median by
    predicted FK error of :data:`RANDOM_SETS` random sets of as many touches), how many
    ``n_candidates`` were found, the ``self_collision`` check and the time taken."""

    touches: ContactSet
    selection: ContactSelection
    predicted: ContactPrediction
    random_median: ContactPrediction
    n_candidates: int
    self_collision: SelfCollisions | None
    time_s: float


def candidate_touches(
    model: KinematicModel,
    targets: ContactTargets,
    n: int,
    rng: np.random.Generator,
    how: tuple[np.ndarray, SelfCollisions | None],
) -> ContactSet:
    """About ``n`` touches of ``targets`` (pairs for distances) by inverse kinematics from random
    configurations of the nominal ``model``, within the joint limits, each clear of the robot
    itself when ``how`` = (marker, collisions) has a check; a target none reaches is an
    error."""
    marker, collisions = how
    if targets.kind == "distance":
        return _pairs(model, targets, n, rng, how)
    names = list(targets.planes or targets.points)
    per_target = max(int(np.ceil(n / len(names))), 1)
    values, labels = [], []
    for name in names:
        found = _touches(model, targets, name, per_target, (rng, marker, collisions))
        values.append(found)
        labels += [name] * len(found)
    count = len(labels)
    axis = targets.axis if targets.kind == "flush" else ""
    return ContactSet(
        model.joints,
        np.concatenate(values),
        (targets.kind,) * count,
        tuple(labels),
        (axis,) * count,
    )


def _touches(model, targets: ContactTargets, name: str, n: int, how: tuple) -> np.ndarray:
    """Up to ``n`` touches (k, J) of one target, a few batches of starts at most."""
    rng, marker, collisions = how
    found = np.empty((0, model.n_joints))
    for _ in range(ROUNDS):
        if len(found) >= n:
            break
        starts = random_configurations(model, n - len(found) + 8, rng)
        if targets.kind == "point":
            values, ok = point_contacts_near(model, targets.points[name], starts, marker)
        else:
            axis = targets.axis if targets.kind == "flush" else None
            values, ok = plane_contacts_near(model, targets.planes[name], starts, marker, axis)
        values = values[ok]
        if collisions is not None and len(values):
            values = values[~collisions.colliding(values)]
        found = np.concatenate([found, values])
    if not len(found):
        raise ModcalError(
            f"target {name} is out of reach of {model.name}'s {model.frames[0]}: no touch within "
            "the joint limits and clear of the robot itself"
        )
    if len(found) < n:
        log.warning("target %s: only %d of %d candidate touches found", name, len(found), n)
    return found[:n]


def _pairs(model, targets: ContactTargets, n: int, rng, how: tuple) -> ContactSet:
    """``n`` ballbar pairs ``D1``, ``D2``..., each configuration clear of the robot itself."""
    marker, collisions = how
    assert targets.length_m is not None
    values = distance_pairs(model, n, targets.length_m, rng, marker)
    if collisions is not None:
        bad = collisions.colliding(values).reshape(-1, 2).any(axis=1)
        values = values.reshape(-1, 2, model.n_joints)[~bad].reshape(-1, model.n_joints)
        if not len(values):
            raise ModcalError(f"no ballbar pair of {n} is clear of the robot itself")
    return _pair_set(model.joints, values, targets.length_m)


def _pair_set(joints: tuple, values: np.ndarray, length_m: float) -> ContactSet:
    pairs = len(values) // 2
    names = tuple(f"D{k}" for k in range(1, pairs + 1) for _ in (0, 1))
    return ContactSet(
        joints, values, ("distance",) * len(names), names, (), np.full(len(names), length_m)
    )


def plan_contacts(
    model: KinematicModel,
    layout: ErrorLayout,
    targets: ContactTargets,
    k: int,
    rng: np.random.Generator,
    options: ContactPlanOptions | None = None,
) -> ContactPlan:
    """Choose ``k`` touches (pairs for distances) of ``targets`` for calibrating ``model``'s
    error ``layout`` from contacts, as ``options`` say (:class:`ContactPlanOptions`)."""
    options = options or ContactPlanOptions()
    with single_threaded_blas():  # small matrices in batches: threads only contend
        return _plan(model, layout, targets, k, rng, options)


def _plan(
    model: KinematicModel,
    layout: ErrorLayout,
    targets: ContactTargets,
    k: int,
    rng: np.random.Generator,
    options: ContactPlanOptions,
) -> ContactPlan:
    """:func:`plan_contacts` on one BLAS thread."""
    started = time.perf_counter()
    collisions = (
        None if options.self_collision is None else SelfCollisions.of(model, options.self_collision)
    )
    marker = np.asarray(options.marker, float)
    pool = candidate_touches(model, targets, options.n_candidates, rng, (marker, collisions))
    design = options.design(model, pool, layout, targets.known_targets())
    groups, minimum = _groups(pool, design)
    least = sum(minimum.values())
    if not (isinstance(k, (int, np.integer)) and max(least, 1) <= k <= design.size):
        unit = "pairs" if targets.kind == "distance" else "touches"
        raise InvalidValueError(
            f"choose {k!r}: it must be from {max(least, 1)} to the {design.size} candidate {unit} "
            "found" + (f" ({POINT_TOUCHES} per fixed point)" if least else "")
        )
    selection = ContactSelector(design, options.criterion, groups, minimum).select(int(k))
    elapsed = time.perf_counter() - started
    random = [design.predict(_random_set(groups, minimum, int(k), rng)) for _ in range(RANDOM_SETS)]
    random.sort(key=lambda p: (p.identified.count, -p.fk_rms_m))
    touches = _ordered(pool, design, selection.chosen, targets)
    options.design(model, touches, layout, targets.known_targets())  # a point's turns checked
    return ContactPlan(
        touches,
        selection,
        design.predict(selection.chosen),
        random[len(random) // 2],
        design.size,
        collisions,
        elapsed,
    )


def _groups(pool: ContactSet, design: ContactDesign) -> tuple[np.ndarray, dict]:
    """Each candidate's target (index) and the least touches of each (fixed points: 3)."""
    first = design.touch_rows[:, 0]
    names = list(dict.fromkeys(pool.targets[i] for i in first))
    groups = np.array([names.index(pool.targets[i]) for i in first])
    minimum = {g: POINT_TOUCHES for g in range(len(names)) if pool.kinds[0] == "point"}
    return groups, minimum


def _random_set(groups: np.ndarray, minimum: dict, k: int, rng: np.random.Generator) -> np.ndarray:
    """``k`` random candidates holding each target's minimum."""
    chosen = [
        int(c)
        for g, least in minimum.items()
        for c in rng.choice(np.flatnonzero(groups == g), least, replace=False)
    ]
    rest = np.setdiff1d(np.arange(len(groups)), chosen)
    return np.concatenate([chosen, rng.choice(rest, k - len(chosen), replace=False)]).astype(int)


def _ordered(
    pool: ContactSet, design: ContactDesign, chosen: np.ndarray, targets: ContactTargets
) -> ContactSet:
    """The chosen candidates' touches, target by target in the order picked (pairs renamed
    ``D1``, ``D2``... as chosen)."""
    rows = design.touch_rows[np.asarray(chosen, int)]
    if targets.kind == "distance":
        assert targets.length_m is not None
        return _pair_set(pool.joint_names, pool.joint_values[rows.ravel()], targets.length_m)
    order = sorted(
        range(len(rows)),
        key=lambda i: list(dict.fromkeys(pool.targets)).index(pool.targets[rows[i, 0]]),
    )
    return pool.subset(rows[order].ravel())


@dataclass(frozen=True)
class ContactScore:
    """:func:`score_contacts`'s answer: the touches' ``predicted`` figures, the combinations they
    leave unidentified (``unidentified``, named over the problem's parameters), the
    ``self_collision`` check (None: none) and ``colliding`` {row (0-based): its closest pair}."""

    predicted: ContactPrediction
    unidentified: tuple[Combination, ...]
    self_collision: SelfCollisions | None
    colliding: dict[int, Closest]


def score_contacts(
    model: KinematicModel,
    layout: ErrorLayout,
    touches: ContactSet,
    known: KnownTargets,
    options: ContactPlanOptions | None = None,
) -> ContactScore:
    """What calibrating ``model``'s ``layout`` on the contact set ``touches`` should identify and
    achieve, the planes and points in ``known`` given (the others estimated), and which touches
    collide with the robot itself; of the ``options``, ``max_std``, ``noise``, ``known_marker``,
    ``marker`` and ``self_collision`` apply."""
    options = options or ContactPlanOptions()
    with single_threaded_blas():
        design = options.design(model, touches, layout, known)
    predicted = design.predict(np.arange(design.size))
    basis = predicted.identified.basis
    _, s, Vt = np.linalg.svd(np.eye(design.layout_size) - basis @ basis.T)
    null = Vt[s > 0.5]
    names = design.parameterisation.layout.names
    collisions = (
        None if options.self_collision is None else SelfCollisions.of(model, options.self_collision)
    )
    colliding: dict[int, Closest] = {}
    if collisions is not None:
        values = touches.joint_values
        bad = np.flatnonzero(collisions.colliding(values))
        closest = collisions.closest(values[bad])
        colliding = {int(r): c for r, c in zip(bad, closest) if c is not None}
    return ContactScore(predicted, null_space_combinations(null, names), collisions, colliding)
