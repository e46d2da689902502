"""Contacts: measurements without a tracker. The tool touches a plane, lies flush on it, touches
one fixed point from several orientations, or two touches are a known distance apart; each row
holds the joint readings of one touch (the residuals:
:mod:`modcal_pin.engine.contact_parameterisation`).

* ``plane``: the tool point lies on the plane ``target``;
* ``flush``: it lies on the plane and the tool axis ``axis`` (``x``, ``-x``, ``y``, ``-y``, ``z``,
  ``-z`` of the measured frame) points along the plane's normal;
* ``point``: the tool point is at the fixed point ``target`` (a socket, a sphere's centre);
* ``distance``: the two rows sharing ``target`` have tool points ``distance_m`` [m] apart (a
  ballbar, a gauge block).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import InvalidValueError
from .measurement_set import MeasurementSet

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

CONTACT_KINDS = ("plane", "flush", "point", "distance")
TOOL_AXES = {"x": (0, 1.0), "-x": (0, -1.0), "y": (1, 1.0), "-y": (1, -1.0), "z": (2, 1.0)}
TOOL_AXES["-z"] = (2, -1.0)


@dataclass(frozen=True, eq=False)
class ContactSet:
    """N touches, read-only, SI: ``joint_names`` / ``joint_values`` (N, J) the readings; per row
    its ``kinds`` (:data:`CONTACT_KINDS`), ``targets`` (the plane, point or pair name), ``axes``
    (the flush rows' tool axis, "" on the others) and ``distance_m`` (the distance rows' length,
    NaN on the others); ``frames``: each row's measured frame (empty: the model's only one).
    A distance pair's two rows are kept next to each other."""

    joint_names: tuple[str, ...]
    joint_values: np.ndarray
    kinds: tuple[str, ...]
    targets: tuple[str, ...]
    axes: tuple[str, ...] = ()
    distance_m: np.ndarray | None = None
    frames: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        values = np.array(self.joint_values, dtype=float)
        n = len(self.kinds)
        if values.shape != (n, len(self.joint_names)) or not np.all(np.isfinite(values)):
            raise InvalidValueError(
                f"contact joint values have shape {values.shape}; expected ({n}, "
                f"{len(self.joint_names)}), finite"
            )
        axes = tuple(self.axes) or ("",) * n
        distance = (
            np.full(n, np.nan) if self.distance_m is None else np.array(self.distance_m, float)
        )
        if len(self.targets) != n or len(axes) != n or distance.shape != (n,):
            raise InvalidValueError("contact rows need one kind, target, axis and distance each")
        if self.frames and len(self.frames) != n:
            raise InvalidValueError(f"{len(self.frames)} frame names for {n} contacts")
        _check_rows(self.kinds, self.targets, axes, distance)
        order = _pairs_together(self.kinds, self.targets)
        set_ = object.__setattr__
        values, distance = values[order], distance[order]
        for key, array in (("joint_values", values), ("distance_m", distance)):
            array.setflags(write=False)
            set_(self, key, array)
        for key, labels in (("kinds", self.kinds), ("targets", self.targets), ("axes", axes)):
            set_(self, key, tuple(labels[i] for i in order))
        set_(self, "frames", tuple(self.frames[i] for i in order) if self.frames else ())

    def __len__(self) -> int:
        return len(self.kinds)

    def rows_of(self, kind: str) -> np.ndarray:
        """The rows (indices) of one kind."""
        return np.flatnonzero(np.asarray(self.kinds, dtype=object) == kind)

    def target_names(self, kind: str) -> tuple[str, ...]:
        """The targets of the rows of ``kind``, in order of first use."""
        return tuple(dict.fromkeys(self.targets[i] for i in self.rows_of(kind)))

    def probe(self) -> MeasurementSet:
        """The touches as a measurement set with nothing measured (their readings and frames), to
        predict the tool poses at."""
        n = len(self)
        rotations = np.tile(np.eye(3), (n, 1, 1))
        return MeasurementSet(
            self.joint_names, self.joint_values, np.zeros((n, 3)), rotations, self.frames
        )

    def subset(self, rows: ArrayLike) -> ContactSet:
        """The rows ``rows`` (a distance pair must be kept or dropped whole)."""
        rows = np.asarray(rows, dtype=int)

        def pick(labels: Sequence) -> tuple:
            return tuple(labels[i] for i in rows) if labels else ()

        return ContactSet(
            self.joint_names,
            self.joint_values[rows],
            pick(self.kinds),
            pick(self.targets),
            pick(self.axes),
            self.distance_m[rows] if self.distance_m is not None else None,
            pick(self.frames),
        )


def _check_rows(
    kinds: Sequence[str], targets: Sequence[str], axes: Sequence[str], distance: np.ndarray
) -> None:
    """Each row's kind, target, axis and distance, and each target's rows, checked (1-based rows
    named)."""
    kind_of: dict[str, str] = {}
    for row, (kind, target, axis) in enumerate(zip(kinds, targets, axes), start=1):
        if kind not in CONTACT_KINDS:
            raise InvalidValueError(f"contact row {row}: kind {kind!r}; allowed: {CONTACT_KINDS}")
        if not (isinstance(target, str) and target):
            raise InvalidValueError(f"contact row {row}: no target named")
        if target in kind_of and kind_of[target] != kind:
            raise InvalidValueError(
                f"contact row {row}: target {target!r} is used with two kinds ({kind_of[target]} "
                f"and {kind}); name each plane, point or pair once"
            )
        kind_of.setdefault(target, kind)
        if kind == "flush" and axis not in TOOL_AXES:
            raise InvalidValueError(
                f"contact row {row}: flush axis {axis!r} is not a unit axis name; allowed: "
                f"{tuple(TOOL_AXES)}"
            )
        if kind == "distance" and not (np.isfinite(distance[row - 1]) and distance[row - 1] > 0):
            raise InvalidValueError(
                f"contact row {row}: distance {distance[row - 1]!r} m; a distance row needs a "
                "length > 0"
            )
    for target, kind in kind_of.items():
        rows = [r + 1 for r, t in enumerate(targets) if t == target]
        if kind == "distance" and len(rows) != 2:
            raise InvalidValueError(
                f"distance pair {target!r} has {len(rows)} row(s) ({rows}); a pair is the two "
                "rows that share a target"
            )
        if kind == "distance" and distance[rows[0] - 1] != distance[rows[1] - 1]:
            raise InvalidValueError(
                f"distance pair {target!r}: its rows {rows} give different distances"
            )
        if kind == "point" and len(rows) < 3:
            raise InvalidValueError(
                f"fixed point {target!r} is touched {len(rows)} time(s) (rows {rows}); it needs "
                "at least 3 touches from distinct orientations"
            )


def _pairs_together(kinds: Sequence[str], targets: Sequence[str]) -> list[int]:
    """Row order with the other rows first, then each distance pair's two rows next to each
    other."""
    others = [i for i, k in enumerate(kinds) if k != "distance"]
    pairs: dict[str, list[int]] = {}
    for i, (kind, target) in enumerate(zip(kinds, targets)):
        if kind == "distance":
            pairs.setdefault(target, []).append(i)
    return others + [i for rows in pairs.values() for i in rows]
