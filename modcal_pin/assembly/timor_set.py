"""A Timor module set read by our own reader of its documented JSON (``modules.json``).

Timor (TUM's ``timor-python``, MIT) describes a modular robot's parts as a set of modules, each a
set of rigid **bodies** joined by **joints**; a body carries **connectors**, the places where it
can be fastened to another module's body. The file (``{"modules": [...]}``) gives per module

* ``header``: ``ID`` (unique in the set), ``name`` (other header fields are kept out);
* ``bodies``: ``ID``, ``mass`` [kg], ``r_com`` [m] (centre of mass in the body frame),
  ``inertia`` (3 x 3) [kg m^2] about the centre of mass, ``connectors``, ``visual`` and
  ``collision`` geometries (visual defaults to collision);
* connectors: ``ID`` (unique in the module), ``pose`` (T_body_connector; the connector's z axis
  points away from its body), ``gender`` (``f``/``female``, ``m``/``male``, ``h``/
  ``hermaphroditic``), ``type`` (e.g. ``schunk``, ``base``, ``eef``) and ``size`` (a list);
* ``joints``: ``ID``, ``type`` (revolute, continuous, prismatic or fixed), ``parent`` and
  ``child`` body, ``poseParent`` (T_parent_joint) and ``poseChild`` (T_joint_child), ``limits``
  (``positionLower``/``positionUpper`` [rad or m], ``peakTorque`` [N m], ``velocity``,
  ``acceleration``), ``gearRatio``, ``motorInertia``, ``frictionCoulomb``, ``frictionViscous``.
  A joint moves its child about (revolute) or along (prismatic) the z axis of the joint frame.

Poses are 4 x 4 homogeneous matrices (or a list of them, multiplied left to right, as Timor
reads them). Geometry: ``box`` (x, y, z: full lengths), ``cylinder`` (r, z: radius and length
along z, centred), ``sphere`` (r) and ``mesh`` (file relative to the set's folder, ``package://``
allowed, and a scale), each at an optional ``pose`` in the body frame. The reader never imports
``timor`` (its import reaches the network). Bad input is an :class:`InvalidValueError` naming the
module, body, connector or joint at fault.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from .template_fields import check_keys, number
from .timor_geometry import finite_or_inf, geometries, pose
from .urdf_writer import Inertial, Shape

GENDERS = {"f": "f", "female": "f", "m": "m", "male": "m", "h": "h", "hermaphroditic": "h"}
JOINT_TYPES = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
JOINT_TYPES |= {"revolute_active": "revolute", "prismatic_active": "prismatic", "fixed": "fixed"}
_BODY_KEYS = {"ID", "mass", "r_com", "inertia", "connectors", "visual", "collision"}
_CONNECTOR_KEYS = {"ID", "pose", "gender", "type", "size"}
_JOINT_KEYS = {"ID", "type", "parent", "child", "passive", "poseParent", "poseChild", "limits"}
_JOINT_KEYS |= {"gearRatio", "motorInertia", "frictionCoulomb", "frictionViscous"}
_LIMIT_KEYS = {"positionLower", "positionUpper", "peakTorque", "velocity", "acceleration"}


@dataclass(frozen=True, eq=False)
class Connector:
    """A connector of a body: ``pose`` T_body_connector (4, 4) [m], ``gender`` f, m or h,
    ``type`` and ``size`` (compared exactly, as Timor does)."""

    id: str
    pose: np.ndarray = field(repr=False)
    gender: str
    type: str
    size: tuple[float, ...]

    def mismatches(self, other: Connector) -> list[str]:
        """What keeps this connector from mating with ``other`` (empty when they mate): female
        mates male, hermaphroditic mates hermaphroditic; types and sizes equal."""
        found = []
        if not ({self.gender, other.gender} == {"f", "m"} or self.gender == other.gender == "h"):
            found.append(f"genders {self.gender} and {other.gender} (f mates m, h mates h)")
        if self.type != other.type:
            found.append(f"types {self.type!r} and {other.type!r}")
        if self.size != other.size:
            found.append(f"sizes {list(self.size)} and {list(other.size)}")
        return found


@dataclass(frozen=True, eq=False)
class Body:
    """A rigid body of a module: its ``inertial`` (None when massless), ``connectors``, and
    ``visuals``/``collisions`` in the body frame."""

    id: str
    inertial: Inertial | None
    connectors: tuple[Connector, ...]
    visuals: tuple[Shape, ...] = ()
    collisions: tuple[Shape, ...] = ()


@dataclass(frozen=True, eq=False)
class Joint:
    """A joint between two bodies of one module: ``type`` revolute, prismatic or fixed; the child
    moves about/along z of the joint frame; ``parent_to_joint`` = T_parent_joint and
    ``joint_to_child`` = T_joint_child (4, 4); limits [rad or m], effort [N m or N], velocity;
    ``gear_ratio`` (motor / joint speed) and ``motor_inertia`` [kg m^2] as Timor gives them."""

    id: str
    type: str
    parent: str
    child: str
    parent_to_joint: np.ndarray = field(repr=False)
    joint_to_child: np.ndarray = field(repr=False)
    lower: float = -math.inf
    upper: float = math.inf
    effort: float = math.inf
    velocity: float = math.inf
    gear_ratio: float = 1.0
    motor_inertia: float = 0.0


@dataclass(frozen=True, eq=False)
class Module:
    """A Timor module: bodies and the joints between them, in file order."""

    id: str
    name: str
    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...] = ()

    def connector(self, connector_id: str) -> tuple[Body, Connector] | None:
        """The body holding connector ``connector_id`` and the connector (None if none has it)."""
        for body in self.bodies:
            for connector in body.connectors:
                if connector.id == connector_id:
                    return body, connector
        return None

    @property
    def connector_ids(self) -> tuple[str, ...]:
        return tuple(c.id for b in self.bodies for c in b.connectors)


@dataclass(frozen=True, eq=False)
class ModuleSet:
    """A Timor module set: ``modules`` by ID, read from ``source`` (a ``modules.json``)."""

    name: str
    source: str
    modules: Mapping[str, Module] = field(repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "modules", MappingProxyType(dict(self.modules)))

    def module(self, module_id: object, where: str = "") -> Module:
        found = self.modules.get(str(module_id)) if isinstance(module_id, (str, int)) else None
        if found is None:
            raise UnknownNameError(
                f"{where + ': ' if where else ''}unknown module ID {module_id!r}; the set "
                f"{self.name} has: {', '.join(sorted(self.modules))}"
            )
        return found


def set_file(path: str | os.PathLike) -> Path:
    """The ``modules.json`` named by ``path``: the file itself or a folder holding one."""
    found = Path(path)
    if found.is_dir():
        found = found / "modules.json"
    if not found.is_file():
        raise ModcalError(
            f"Timor module set {str(path)!r} not found: give a modules.json file or a folder "
            "holding one"
        )
    return found


def is_module_set(path: str | os.PathLike | None) -> bool:
    """Whether ``path`` names a Timor module set (a ``*.json`` file, or a folder holding a
    ``modules.json``) rather than a folder of URDF templates."""
    if path is None:
        return False
    found = Path(path)
    return (found.is_file() and found.suffix.lower() == ".json") or (
        found.is_dir() and (found / "modules.json").is_file()
    )


def load_module_set(path: str | os.PathLike) -> ModuleSet:
    """The Timor module set in ``path`` (a ``modules.json`` or a folder holding one); named after
    its folder, as Timor names it. Mesh files are resolved against that folder."""
    file = set_file(path)
    where = f"Timor module set {file}"
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read {where}: {err}") from None
    except json.JSONDecodeError as err:
        raise InvalidValueError(f"{where} is not valid JSON: {err}") from None
    raw = data.get("modules") if isinstance(data, dict) else None
    if not isinstance(raw, list) or not raw:
        raise InvalidValueError(
            f'{where} is not a Timor module set: expected {{"modules": [{{header, bodies, '
            f"joints}}, ...]}}, found {_describe(data)}"
        )
    modules: dict[str, Module] = {}
    for k, entry in enumerate(raw):
        module = _module(entry, f"{where}: module {k}", file.parent)
        if module.id in modules:
            raise InvalidValueError(f"{where}: module ID {module.id!r} is given twice")
        modules[module.id] = module
    return ModuleSet(file.parent.name, str(file), modules)


def _describe(data: object) -> str:
    if isinstance(data, dict):
        return f"the keys {sorted(map(str, data))}"
    return f"a {type(data).__name__}"


def _module(entry: object, where: str, folder: Path) -> Module:
    if not isinstance(entry, dict) or not isinstance(entry.get("header"), dict):
        raise InvalidValueError(f"{where} must be a mapping with 'header' {{ID, name}}, 'bodies'")
    check_keys(entry, {"header", "bodies", "joints"}, where)
    header = entry["header"]
    if not isinstance(header.get("ID"), (str, int)) or isinstance(header.get("ID"), bool):
        raise InvalidValueError(f"{where}: header ID {header.get('ID')!r} is not a string")
    module_id = str(header["ID"])
    where = f"{where.rsplit(': ', 1)[0]}: module {module_id!r}"
    raw_bodies = entry.get("bodies")
    if not isinstance(raw_bodies, list) or not raw_bodies:
        raise InvalidValueError(f"{where}: 'bodies' must be a non-empty list")
    bodies = tuple(_body(b, where, folder) for b in raw_bodies)
    _check_unique([b.id for b in bodies], "body", where)
    _check_unique([c.id for b in bodies for c in b.connectors], "connector", where)
    raw_joints = entry.get("joints") or []
    if not isinstance(raw_joints, list):
        raise InvalidValueError(f"{where}: 'joints' must be a list")
    ids = {b.id for b in bodies}
    joints = tuple(_joint(j, where, ids) for j in raw_joints)
    _check_unique([j.id for j in joints], "joint", where)
    return Module(module_id, str(header.get("name", module_id)), bodies, joints)


def _check_unique(ids: list[str], what: str, where: str) -> None:
    seen = set()
    for found in ids:
        if found in seen:
            raise InvalidValueError(f"{where}: {what} ID {found!r} is used twice in the module")
        seen.add(found)


def _identifier(value: object, where: str) -> str:
    if isinstance(value, bool) or not isinstance(value, (str, int)) or str(value) == "":
        raise InvalidValueError(f"{where}: ID {value!r}; an ID is a non-empty string")
    return str(value)


def _body(raw: object, where: str, folder: Path) -> Body:
    if not isinstance(raw, dict):
        raise InvalidValueError(f"{where}: a body must be a mapping {{ID, mass, r_com, ...}}")
    body_id = _identifier(raw.get("ID"), f"{where}: body")
    here = f"{where}, body {body_id!r}"
    check_keys(raw, _BODY_KEYS, here)
    raw_connectors = raw.get("connectors") or []
    if not isinstance(raw_connectors, list):
        raise InvalidValueError(f"{here}: 'connectors' must be a list")
    connectors = tuple(_connector(c, here) for c in raw_connectors)
    collisions = geometries(raw.get("collision"), f"{here}: collision", folder)
    if raw.get("visual") is None:
        visuals = collisions
    else:
        visuals = geometries(raw["visual"], f"{here}: visual", folder)
        if any(s.mesh.lower().endswith(".wrl") for s in collisions):
            collisions = visuals  # VRML, which URDF readers do not load (Timor's replace_wrl)
    return Body(body_id, _inertial(raw, here), connectors, visuals, collisions)


def _inertial(raw: dict, where: str) -> Inertial | None:
    missing = [k for k in ("mass", "r_com", "inertia") if k not in raw]
    if missing:
        raise InvalidValueError(
            f"{where} has no {', '.join(missing)}; a body gives mass [kg], r_com [m] and "
            "inertia (3 x 3) [kg m^2]"
        )
    mass = number(raw["mass"], f"{where}: mass", minimum=0.0)
    com = raw["r_com"]
    try:
        inertia = np.asarray(raw["inertia"], dtype=object)
    except ValueError:  # ragged rows
        inertia = np.empty(0)
    if not (isinstance(com, list) and len(com) == 3) or inertia.shape != (3, 3):
        raise InvalidValueError(
            f"{where}: r_com {com!r} and inertia must be 3 numbers [m] and 3 x 3 [kg m^2]"
        )
    values = np.array([[number(v, f"{where}: inertia") for v in row] for row in inertia])
    if not np.allclose(values, values.T, rtol=0, atol=1e-12):
        raise InvalidValueError(f"{where}: inertia {values.tolist()} is not symmetric")
    if mass == 0.0:
        return None
    values.setflags(write=False)
    return Inertial(mass, tuple(number(v, f"{where}: r_com") for v in com), values)


def _connector(raw: object, where: str) -> Connector:
    if not isinstance(raw, dict):
        raise InvalidValueError(f"{where}: a connector must be a mapping {{ID, pose, gender, ...}}")
    connector_id = _identifier(raw.get("ID"), f"{where}: connector")
    here = f"{where}, connector {connector_id!r}"
    check_keys(raw, _CONNECTOR_KEYS, here)
    gender = raw.get("gender", "h")
    if gender not in GENDERS:
        raise InvalidValueError(f"{here}: gender {gender!r}; allowed: {', '.join(GENDERS)}")
    size = raw.get("size", [])
    size = size if isinstance(size, list) else [size]
    return Connector(
        connector_id,
        pose(raw.get("pose"), f"{here}: pose"),
        GENDERS[gender],
        str(raw.get("type", "")),
        tuple(number(v, f"{here}: size") for v in size),
    )


def _joint(raw: object, where: str, bodies: set[str]) -> Joint:
    if not isinstance(raw, dict):
        raise InvalidValueError(f"{where}: a joint must be a mapping {{ID, type, parent, child}}")
    joint_id = _identifier(raw.get("ID"), f"{where}: joint")
    here = f"{where}, joint {joint_id!r}"
    check_keys(raw, _JOINT_KEYS, here)
    kind = raw.get("type")
    if kind not in JOINT_TYPES:
        raise InvalidValueError(f"{here}: type {kind!r}; allowed: {', '.join(JOINT_TYPES)}")
    if raw.get("passive", False) in (True, "True", "true"):
        raise InvalidValueError(f"{here} is passive; passive joints are not supported (Timor too)")
    ends = [str(raw.get(end)) for end in ("parent", "child")]
    for end, body in zip(("parent", "child"), ends):
        if body not in bodies:
            raise InvalidValueError(
                f"{here}: {end} body {body!r} is not in the module; bodies: {sorted(bodies)}"
            )
    if ends[0] == ends[1]:
        raise InvalidValueError(f"{here}: parent and child are the same body {ends[0]!r}")
    limits = raw.get("limits", {})
    if not isinstance(limits, dict):
        raise InvalidValueError(f"{here}: 'limits' must be a mapping of {sorted(_LIMIT_KEYS)}")
    check_keys(limits, _LIMIT_KEYS, f"{here}: limits")
    bound = {k: finite_or_inf(v, f"{here}: {k}") for k, v in limits.items() if v is not None}
    lower, upper = bound.get("positionLower", -math.inf), bound.get("positionUpper", math.inf)
    if JOINT_TYPES[kind] != "fixed" and not lower < upper:
        raise InvalidValueError(f"{here}: limits [{lower}, {upper}]; lower must be below upper")
    return Joint(
        joint_id,
        JOINT_TYPES[kind],
        ends[0],
        ends[1],
        pose(raw.get("poseParent"), f"{here}: poseParent"),
        pose(raw.get("poseChild"), f"{here}: poseChild"),
        lower,
        upper,
        bound.get("peakTorque", math.inf),
        bound.get("velocity", math.inf),
        number(raw.get("gearRatio", 1.0), f"{here}: gearRatio"),
        number(raw.get("motorInertia", 0.0), f"{here}: motorInertia", minimum=0.0),
    )
