"""Self-collision of a robot: its URDF's ``<collision>`` geometry in Pinocchio (coal), the link
pairs worth checking, and which configurations put two of them in contact or closer than a
clearance.

Every pair of geometry objects is checked except
* pairs on one rigid body: the same Pinocchio joint (links merged through fixed joints);
* adjacent bodies: a joint and its parent joint, where a parent joint without any collision
  geometry is passed through to its own parent (as MoveIt's setup assistant does), so two
  housings meeting at a bare joint are adjacent too;
* pairs an SRDF's ``<disable_collisions link1= link2=>`` names;
* pairs already in contact at the zero configuration: touching by design (MoveIt's "default"
  collisions).
A pair that the zero configuration puts closer than the clearance (but not in contact) is
checked for contact only. Distances are in metres; a configuration "collides" when a checked
pair is in contact or closer than its clearance (coal's security margin).
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from .chains import names_hint
from .model import KinematicModel
from .packages import resolve_uri

log = logging.getLogger(__name__)

DEFAULT_CLEARANCE_M = 0.005  # the nominal shapes are off by the very errors being calibrated


@dataclass(frozen=True)
class CollisionRule:
    """How self-collision is judged: ``clearance_m`` [m] >= 0, the distance two checked links must
    keep; ``srdf`` the path of an SRDF whose ``<disable_collisions>`` pairs are never checked."""

    clearance_m: float = DEFAULT_CLEARANCE_M
    srdf: str | os.PathLike | None = None

    def __post_init__(self) -> None:
        c = self.clearance_m
        if isinstance(c, bool) or not isinstance(c, (int, float, np.floating, np.integer)):
            raise InvalidValueError(f"clearance {c!r}: give a distance in m, a number >= 0")
        if not (np.isfinite(c) and c >= 0):
            raise InvalidValueError(f"clearance {c!r} m: it must be a finite number >= 0")
        object.__setattr__(self, "clearance_m", float(c))


@dataclass(frozen=True)
class Closest:
    """A configuration's closest checked pair: the two geometry objects' links and their signed
    distance [m] (0 or below: in contact; coal gives the penetration depth of convex shapes as a
    negative distance, and for meshes in contact 0 or a part of it)."""

    links: tuple[str, str]
    distance_m: float


class SelfCollisions:
    """A robot's collision geometry and checked pairs (build with :meth:`of`). ``pairs``: the
    checked (link, link) pairs; ``excluded`` {reason: pairs} the ones left out."""

    def __init__(
        self, model: KinematicModel, geometry: pin.GeometryModel, rule: CollisionRule
    ) -> None:
        self._model = model
        self._pm = model.pinocchio_model()
        self._geometry = geometry
        self.rule = rule
        candidates = _all_pairs(self._pm, geometry)
        self.excluded: dict[str, list[tuple[str, str]]] = {
            why: self._names([p for p in candidates if p[2] == why])
            for why in ("one body", "adjacent")
        }
        pairs = [(a, b) for a, b, why in candidates if why is None]
        disabled = _srdf_pairs(rule.srdf, {str(f.name) for f in self._pm.frames})
        self.excluded["srdf"] = self._names([p for p in pairs if self._link_pair(p) in disabled])
        pairs = [p for p in pairs if self._link_pair(p) not in disabled]
        self._use(pairs, np.zeros(len(pairs)))
        at_zero = self._distances(pin.neutral(self._pm))
        touching = at_zero <= 0
        self.excluded["in contact at zero"] = self._names([p for p, t in zip(pairs, touching) if t])
        kept = [p for p, t in zip(pairs, touching) if not t]
        near = at_zero[~touching] < rule.clearance_m
        self._use(kept, np.where(near, 0.0, rule.clearance_m))
        self.pairs = self._names(kept)
        self.contact_only = self._names([p for p, n in zip(kept, near) if n])
        self._pool = pin.GeometryPool(self._pm, self._geometry, 1)
        for data in self._pool.getGeometryDatas():
            for request, margin in zip(data.collisionRequests, self._margins):
                request.security_margin = float(margin)
        if self.excluded["in contact at zero"]:
            log.info(
                "link pairs in contact at the zero configuration are not checked: %s",
                _pair_text(self.excluded["in contact at zero"]),
            )

    # -- building ------------------------------------------------------------------------------
    @classmethod
    def of(cls, model: KinematicModel, rule: CollisionRule | None = None) -> SelfCollisions | None:
        """The checker of ``model``'s URDF collision geometry, or None (and a warning) when there
        is none: a robot not loaded from a URDF, or a URDF without ``<collision>`` shapes."""
        rule = CollisionRule() if rule is None else rule
        geometry = collision_geometry(model)
        if geometry is None or geometry.ngeoms < 2:
            log.warning("URDF has no collision geometry; poses are not checked for self-collision")
            return None
        return cls(model, geometry, rule)

    def _link(self, g: int) -> str:
        return str(self._pm.frames[self._geometry.geometryObjects[g].parentFrame].name)

    def _link_pair(self, pair: tuple[int, int]) -> frozenset[str]:
        return frozenset((self._link(pair[0]), self._link(pair[1])))

    def _names(self, pairs: list) -> list[tuple[str, str]]:
        return list(dict.fromkeys((self._link(p[0]), self._link(p[1])) for p in pairs))

    def _use(self, pairs: list[tuple[int, int]], margins: np.ndarray) -> None:
        self._geometry.removeAllCollisionPairs()
        for a, b in pairs:
            self._geometry.addCollisionPair(pin.CollisionPair(a, b))
        self._margins = np.asarray(margins, float)
        self._data = self._geometry.createData()
        for request, margin in zip(self._data.collisionRequests, self._margins):
            request.security_margin = float(margin)

    def _distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distance [m] of every checked pair at Pinocchio configuration ``q``."""
        data = self._pm.createData()
        pin.computeDistances(self._pm, data, self._geometry, self._data, q)
        return np.array([r.min_distance for r in self._data.distanceResults])

    # -- checking ------------------------------------------------------------------------------
    def colliding(self, values: np.ndarray) -> np.ndarray:
        """Which chain-joint configurations (N, J) [rad, m] put a checked pair in contact or
        closer than its clearance: (N,) bool. Runs in Pinocchio's batch (one C++ loop)."""
        Q = self._model.configurations(values)
        if not len(self.pairs) or not len(Q):
            return np.zeros(len(Q), bool)
        Q_columns = np.asfortranarray(Q.T)
        return np.asarray(pin.computeCollisionsInParallel(1, self._pool, Q_columns, True), bool)

    def closest(self, values: np.ndarray) -> list[Closest | None]:
        """Each configuration's closest checked pair and its distance (None: no pair checked);
        costs a distance query per pair (milliseconds per configuration for meshes)."""
        out: list[Closest | None] = []
        for q in self._model.configurations(values):
            if not len(self.pairs):
                out.append(None)
                continue
            distances = self._distances(q)
            k = int(np.argmin(distances))
            pair = self._geometry.collisionPairs[k]
            links = (self._link(pair.first), self._link(pair.second))
            out.append(Closest(links, float(distances[k])))
        return out


def collision_geometry(model: KinematicModel) -> pin.GeometryModel | None:
    """Pinocchio's collision model of ``model``'s URDF (None without a URDF). Mesh URIs are
    resolved in the model's package folders; a collision whose mesh is missing is left out, with
    a warning naming its link."""
    if model.source_urdf is None:
        return None
    try:
        root = etree.fromstring(model.source_urdf.encode("utf-8"))
    except etree.XMLSyntaxError as err:
        raise InvalidValueError(f"the robot's URDF is not valid XML: {err}") from None
    base_dir = (
        str(Path(model.source).parent) if model.source and Path(model.source).is_file() else None
    )
    for visual in list(root.iter("visual")):
        visual.getparent().remove(visual)
    missing = []
    for collision in list(root.iter("collision")):
        for mesh in collision.iter("mesh"):
            path = resolve_uri(mesh.get("filename", ""), model.package_dirs, base_dir)
            if path is None:
                missing.append(str(collision.getparent().get("name")))
                collision.getparent().remove(collision)
                break
            mesh.set("filename", path)
    if missing:
        log.warning(
            "collision meshes not found for %s: those links are not checked for self-collision "
            "(pass the meshes' folder as package_dirs; modcal: --package-dir DIR)",
            names_hint(dict.fromkeys(missing)),
        )
    text = etree.tostring(root, encoding="unicode")
    try:
        return pin.buildGeomFromUrdfString(model.pinocchio_model(), text, pin.COLLISION)
    except (RuntimeError, ValueError) as err:
        raise ModcalError(f"cannot load the robot's collision geometry: {err}") from None


def _all_pairs(pm: pin.Model, geometry: pin.GeometryModel) -> list[tuple[int, int, str | None]]:
    """Every pair of geometry objects (a, b) with why it is left out ("one body", "adjacent") or
    None."""
    joints = [g.parentJoint for g in geometry.geometryObjects]
    bearing = set(joints)

    def shaped_parent(j: int) -> int:
        parent = pm.parents[j]
        while parent > 0 and parent not in bearing:
            parent = pm.parents[parent]
        return parent

    out: list[tuple[int, int, str | None]] = []
    for a in range(len(joints)):
        for b in range(a + 1, len(joints)):
            ja, jb = joints[a], joints[b]
            if ja == jb:
                why: str | None = "one body"
            elif (ja > 0 and shaped_parent(ja) == jb) or (jb > 0 and shaped_parent(jb) == ja):
                why = "adjacent"
            else:
                why = None
            out.append((a, b, why))
    return out


def _srdf_pairs(srdf: str | os.PathLike | None, links: set[str]) -> set[frozenset[str]]:
    """The link pairs an SRDF's ``<disable_collisions>`` elements name; a link that is not one of
    the robot's ``links`` is an :class:`UnknownNameError`."""
    if srdf is None:
        return set()
    try:
        root = etree.parse(str(srdf)).getroot()
    except OSError as err:
        raise ModcalError(f"cannot read the SRDF {str(srdf)!r}: {err}") from None
    except etree.XMLSyntaxError as err:
        raise InvalidValueError(f"SRDF {str(srdf)!r} is not valid XML: {err}") from None
    out = set()
    for element in root.iter("disable_collisions"):
        pair = (element.get("link1"), element.get("link2"))
        if None in pair:
            raise InvalidValueError(
                f"SRDF {str(srdf)!r}, line {element.sourceline}: <disable_collisions> needs "
                "link1 and link2"
            )
        for link in pair:
            if link not in links:
                raise UnknownNameError(
                    f"SRDF {str(srdf)!r}, line {element.sourceline}: link {link!r} is not a link "
                    "of this robot (is the SRDF for another robot?)"
                )
        out.add(frozenset(pair))
    return out


def _pair_text(pairs: list[tuple[str, str]], limit: int = 8) -> str:
    shown = ", ".join(f"{a}-{b}" for a, b in pairs[:limit])
    return shown + (f", ... ({len(pairs) - limit} more)" if len(pairs) > limit else "")
