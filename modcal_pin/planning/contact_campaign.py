"""A contact campaign rehearsed: a true robot touches drawn planes, points or ballbar pairs, each
touch off by the contact noise, and the joint readings are what a calibration gets
(:class:`~modcal_pin.measurements.contacts.ContactSet`).

The noise of a touch is where it really met its target: a plane moved along its normal by
``N(0, noise_m)`` and, for flush touches, tilted by ``N(0, noise_rad)`` about two axes through the
touched point; a point moved by ``N(0, noise_m)`` per axis; a ballbar's length by
``N(0, noise_m)``. The touch is then exact on that target (:mod:`.contact_simulation`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..exceptions import InvalidValueError, ModcalError
from ..measurements.contacts import ContactSet
from ..measurements.probe import sampling_limits
from ..robot.model import KinematicModel
from .contact_simulation import (
    Plane,
    distance_pairs,
    plane_contacts,
    plane_contacts_near,
    point_contacts,
    point_contacts_near,
    random_plane,
    random_point,
)

KINDS = ("plane", "flush", "point", "distance")
FLUSH_AXIS = "-z"  # the drawn planes face the tool: its z axis points into them
BALLBAR_M = 0.3  # the length of a simulated ballbar [m]


@dataclass(frozen=True)
class Campaign:
    """What to touch: ``kind`` (:data:`KINDS`), ``targets`` planes, points or pairs, ``touches``
    touches each (a pair is two), the contact noise ``noise_m`` [m] and ``noise_rad`` [rad], and
    the tool point ``marker`` (3,) [m] in the measured frame."""

    kind: str
    targets: int = 3
    touches: int = 30
    noise_m: float = 0.0
    noise_rad: float = 0.0
    marker: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InvalidValueError(f"contact kind {self.kind!r}; allowed: {KINDS}")
        for name in ("targets", "touches"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, int) and value >= 1):
                raise InvalidValueError(f"{name} {value!r}; it must be an integer >= 1")
        if self.kind == "point" and self.touches < 3:
            raise InvalidValueError("a fixed point needs at least 3 touches")
        for name in ("noise_m", "noise_rad"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise InvalidValueError(f"{name} {getattr(self, name)!r}; it must be >= 0")


def contact_campaign(
    truth: KinematicModel, campaign: Campaign, rng: np.random.Generator
) -> tuple[ContactSet, dict]:
    """The touches of ``campaign`` by ``truth`` and the true targets ({"planes": {name: {normal,
    offset_m}}, "points": {name: {xyz}}, "pairs": {name: {distance_m}}}, the chain's base frame).
    Targets are named ``P1``, ``S1``, ``D1``... The same ``rng`` draws everything. With several
    measured frames (both hands of a humanoid) each frame touches ``campaign.targets`` targets of
    its own, numbered on from the frame before; its rows name it (``frames``) and hold the joints
    off its chain at the middle of their ranges."""
    marker = np.asarray(campaign.marker, dtype=float)
    make = {"plane": _plane_rows, "flush": _plane_rows, "point": _point_rows, "distance": _pairs}
    if len(truth.frames) == 1:
        return make[campaign.kind](truth, campaign, marker, rng)
    return _per_frame(truth, campaign, (make[campaign.kind], marker), rng)


def _per_frame(truth, campaign: Campaign, how: tuple, rng) -> tuple[ContactSet, dict]:
    """The touches of each measured frame in turn (``how``: the kind's maker and the marker), on
    targets of its own, merged into one set whose rows name their frame."""
    make, marker = how
    low, high = sampling_limits(truth)
    parts: list[tuple[np.ndarray, ContactSet]] = []
    drawn: dict[str, dict] = {}
    for i, frame in enumerate(truth.frames):
        one = replace(truth, frames=(frame,))
        contacts, targets = make(one, campaign, marker, rng, 1 + i * campaign.targets)
        values = np.tile((low + high) / 2, (len(contacts), 1))  # the joints off its chain
        values[:, [truth.joints.index(j) for j in one.joints]] = contacts.joint_values
        parts.append((values, contacts))
        for key, entries in targets.items():
            drawn.setdefault(key, {}).update(entries)
    return ContactSet(
        truth.joints,
        np.vstack([values for values, _ in parts]),
        sum((c.kinds for _, c in parts), ()),
        sum((c.targets for _, c in parts), ()),
        sum((c.axes for _, c in parts), ()),
        np.concatenate([c.distance_m for _, c in parts]),
        sum(((f,) * len(c) for f, (_, c) in zip(truth.frames, parts)), ()),
    ), drawn


def _plane_rows(truth, campaign: Campaign, marker, rng, first: int = 1) -> tuple[ContactSet, dict]:
    axis = FLUSH_AXIS if campaign.kind == "flush" else None
    values, names, planes = [], [], {}
    for k in range(first, first + campaign.targets):
        plane = random_plane(truth, rng, marker)
        planes[f"P{k}"] = {"normal": plane.normal.tolist(), "offset_m": float(plane.offset)}
        for _ in range(campaign.touches):
            values.append(_noisy_touch(truth, plane, (marker, axis), campaign, rng))
            names.append(f"P{k}")
    n = len(names)
    contacts = ContactSet(
        truth.joints, np.array(values), (campaign.kind,) * n, tuple(names), (axis or "",) * n
    )
    return contacts, {"planes": planes}


def _noisy_touch(truth, plane: Plane, how: tuple, campaign: Campaign, rng) -> np.ndarray:
    """One touch of ``plane`` (``how``: the marker and the flush axis or None) where the noise
    puts the plane for it: the exact touch first, then the one nearest it on the moved plane."""
    marker, axis = how
    exact = plane_contacts(truth, plane, 1, rng, marker, axis)
    pose = truth.frame_placements(exact)[0]
    touched = pose[:3, :3] @ marker + pose[:3, 3]
    normal = plane.normal.copy()
    if axis is not None and campaign.noise_rad:
        normal = normal + rng.normal(0.0, campaign.noise_rad, 3)
        normal -= (normal @ plane.normal - 1.0) * plane.normal  # a tilt, no stretch
    shift = rng.normal(0.0, campaign.noise_m) if campaign.noise_m else 0.0
    met = Plane.through(touched + shift * plane.normal, normal)
    values, found = plane_contacts_near(truth, met, exact, marker, axis)
    if not found[0]:
        raise ModcalError("a noisy touch next to an exact one is out of the joint limits")
    return values[0]


def _point_rows(truth, campaign: Campaign, marker, rng, first: int = 1) -> tuple[ContactSet, dict]:
    values, names, points = [], [], {}
    for k in range(first, first + campaign.targets):
        point = random_point(truth, rng, marker)
        points[f"S{k}"] = {"xyz": point.tolist()}
        exact = point_contacts(truth, point, campaign.touches, rng, marker)
        for start in exact:  # each touch at the point moved by the noise, near its exact one
            met = point + rng.normal(0.0, campaign.noise_m, 3) if campaign.noise_m else point
            near, found = point_contacts_near(truth, met, start[None], marker)
            if not found[0]:
                raise ModcalError("a noisy touch next to an exact one is out of the joint limits")
            values.append(near[0])
            names.append(f"S{k}")
    n = len(names)
    return ContactSet(truth.joints, np.array(values), ("point",) * n, tuple(names)), {
        "points": points
    }


def _pairs(truth, campaign: Campaign, marker, rng, first: int = 1) -> tuple[ContactSet, dict]:
    """``targets`` x ``touches`` ballbar pairs, each its own target ``D<k>.<i>``, each seated off
    by the noise (its true length ``BALLBAR_M + N(0, noise_m)``; the data state ``BALLBAR_M``)."""
    values, names, lengths, pairs = [], [], [], {}
    for k in range(first, first + campaign.targets):
        for i in range(1, campaign.touches + 1):
            true = BALLBAR_M + (rng.normal(0.0, campaign.noise_m) if campaign.noise_m else 0.0)
            values += list(distance_pairs(truth, 1, true, rng, marker))
            names += [f"D{k}.{i}"] * 2
            lengths += [BALLBAR_M, BALLBAR_M]
            pairs[f"D{k}.{i}"] = {"distance_m": float(true)}
    n = len(names)
    contacts = ContactSet(
        truth.joints, np.array(values), ("distance",) * n, tuple(names), (), np.array(lengths)
    )
    return contacts, {"pairs": pairs}
