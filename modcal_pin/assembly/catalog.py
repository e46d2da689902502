"""The module catalog: one template per link module type and per connector type.

A catalog is a folder of YAML files, one template per file, named ``<TYPE>.yaml`` (``Lr1.yaml``,
``Jv2.yaml``, ...). The packaged catalog (:func:`default_catalog_dir`) holds the paper's module
series: revolute ``Lr``, cubic ``Lc`` and prismatic ``Lp`` modules, large (suffix 1) and small
(suffix 2), and the connectors ``Jr``, ``Jp``, ``Jv`` (suffix 1 large connector, 2 adapter large to
small, 3 small connector). ``urdf_templates/README.md`` documents the format; in short:

* a **module** (``kind: module``) has a ``size`` (large or small), its ``sockets`` (face ``+x`` ..
  ``-z`` -> centre-to-socket ``distance`` [m] and, for the one actuated socket, ``actuated:
  revolute`` or ``prismatic``), the ``joint`` limits of its actuated socket, ``inertial`` and
  ``geometry`` (boxes and cylinders in the module frame, whose origin is the module centre);
* a **connector** (``kind: connector``) has the ``joint`` it makes (revolute, prismatic or fixed),
  the pair of module sizes it ``joins``, the ``length`` it adds between the mating faces (0 for the
  paper's series), and optional ``inertial`` and ``geometry`` in the connector frame (origin on the
  mating face, ``+z`` the outward normal of the socket it is fastened to, ``+x`` the port's
  orientation vector).

Users can load their own folder with :func:`load_catalog`; it replaces the packaged catalog.
"""

from __future__ import annotations

import functools
import importlib.resources
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import yaml

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from ..yaml_files import load_yaml, yaml_problem
from .template_fields import check_keys, inertial, number, shapes
from .urdf_writer import Inertial, Shape

log = logging.getLogger(__name__)

FACES = ("+x", "-x", "+y", "-y", "+z", "-z")
SIZES = ("large", "small")
ACTUATIONS = ("revolute", "prismatic")
CONNECTOR_JOINTS = ("revolute", "prismatic", "fixed")
TEMPLATE_SUFFIXES = (".yaml", ".yml")

_MODULE_KEYS = {"kind", "name", "description", "size", "sockets", "joint", "inertial", "geometry"}
_CONNECTOR_KEYS = {
    "kind",
    "name",
    "description",
    "joint",
    "joins",
    "length",
    "inertial",
    "geometry",
}


# -- templates -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Socket:
    """A socket of a module: its ``face``, centre-to-socket ``distance`` [m] and ``actuated``
    (None for a fixed socket, "revolute" for a rotating, "prismatic" for a translating one)."""

    face: str
    distance: float
    actuated: str | None = None


@dataclass(frozen=True)
class JointLimits:
    """Limits of a module's actuated socket: rad (revolute) or m (prismatic); effort, velocity."""

    lower: float
    upper: float
    effort: float = 100.0
    velocity: float = 1.0


@dataclass(frozen=True)
class ModuleTemplate:
    """A link module type; ``source`` is the file it came from."""

    name: str
    size: str
    sockets: tuple[Socket, ...]
    limits: JointLimits | None
    inertial: Inertial | None
    shapes: tuple[Shape, ...] = ()
    description: str = ""
    source: str = ""

    def find_socket(self, face: str) -> Socket | None:
        """The socket on ``face``, or None."""
        return next((s for s in self.sockets if s.face == face), None)

    def socket(self, face: str) -> Socket:
        """The socket on ``face``; an UnknownNameError naming the module's faces when it has none
        there."""
        found = self.find_socket(face)
        if found is None:
            raise UnknownNameError(
                f"module {self.name!r} has no socket {face}; its sockets: {', '.join(self.faces)}"
            )
        return found

    @property
    def faces(self) -> tuple[str, ...]:
        return tuple(s.face for s in self.sockets)

    @property
    def actuated_socket(self) -> Socket | None:
        return next((s for s in self.sockets if s.actuated), None)


@dataclass(frozen=True)
class ConnectorTemplate:
    """A connector (joint) type: the ``joint`` it makes, the module sizes it ``joins`` (sorted pair)
    and the ``length`` [m] it adds between the mating faces."""

    name: str
    joint: str
    joins: tuple[str, str]
    length: float = 0.0
    inertial: Inertial | None = None
    shapes: tuple[Shape, ...] = ()
    description: str = ""
    source: str = ""

    @property
    def actuation(self) -> str | None:
        """The socket actuation this connector needs at one end (None for a fixed connector)."""
        return None if self.joint == "fixed" else self.joint


@dataclass(frozen=True)
class Catalog:
    """Module and connector templates by type name, read-only."""

    folder: str
    modules: Mapping[str, ModuleTemplate] = field(repr=False)
    connectors: Mapping[str, ConnectorTemplate] = field(repr=False)

    def __post_init__(self):
        object.__setattr__(self, "modules", MappingProxyType(dict(self.modules)))
        object.__setattr__(self, "connectors", MappingProxyType(dict(self.connectors)))

    def module(self, name: str, where: str = "") -> ModuleTemplate:
        template = self.modules.get(name) if isinstance(name, str) else None
        if template is None:
            raise UnknownNameError(
                f"{where + ': ' if where else ''}unknown module type {name!r}; the catalog "
                f"{self.folder} has: {', '.join(sorted(self.modules)) or 'none'}"
            )
        return template

    def connector(self, name: str, where: str = "") -> ConnectorTemplate:
        template = self.connectors.get(name) if isinstance(name, str) else None
        if template is None:
            raise UnknownNameError(
                f"{where + ': ' if where else ''}unknown connector type {name!r}; the catalog "
                f"{self.folder} has: {', '.join(sorted(self.connectors)) or 'none'}"
            )
        return template

    def connectors_for(self, joint: str, sizes) -> tuple[str, ...]:
        """Names of the connectors that make ``joint`` between modules of ``sizes`` (for hints)."""
        pair = tuple(sorted(sizes))
        return tuple(
            sorted(n for n, c in self.connectors.items() if c.joint == joint and c.joins == pair)
        )


# -- locating and loading --------------------------------------------------------------------------
def default_catalog_dir():
    """The packaged catalog folder, in an installed wheel or an editable checkout.

    A wheel carries the templates as ``modcal_pin/urdf_templates`` (hatch force-include); an
    editable checkout has them at the top level, beside the ``modcal_pin`` package (where
    ``importlib.resources`` does not look). Returns a ``Path`` (or a resources ``Traversable`` when
    the package is imported from a zip file).
    """
    packaged = importlib.resources.files("modcal_pin") / "urdf_templates"
    if packaged.is_dir():
        return packaged
    checkout = Path(__file__).resolve().parents[2] / "urdf_templates"
    if checkout.is_dir():
        return checkout
    raise ModcalError(
        f"the packaged module catalog is missing: neither {packaged} nor {checkout} exists; "
        "reinstall modcal_pin or pass a catalog folder"
    )


def load_catalog(folder=None) -> Catalog:
    """The catalog in ``folder`` (default: the packaged one, see :func:`default_catalog_dir`).

    Every ``*.yaml``/``*.yml`` file in the folder is one template named after the file; other
    files (e.g. a README) are ignored. A bad template raises an :class:`InvalidValueError` naming
    the file. A Timor module set (``modules.json``) is read by
    :func:`modcal_pin.assembly.timor_set.load_module_set` instead.
    """
    if folder is None:
        return _default_catalog()
    path = Path(folder)
    if not path.is_dir():
        raise ModcalError(f"catalog folder {str(folder)!r} does not exist or is not a folder")
    return _load_folder(path)


@functools.lru_cache(maxsize=1)
def _default_catalog() -> Catalog:
    return _load_folder(default_catalog_dir())


def _load_folder(folder) -> Catalog:
    modules, connectors = {}, {}
    files = sorted(
        (f for f in folder.iterdir() if f.is_file() and f.name.endswith(TEMPLATE_SUFFIXES)),
        key=lambda f: f.name,
    )
    for entry in files:
        stem = entry.name.rsplit(".", 1)[0]
        where = f"template {entry}"
        try:
            data = load_yaml(entry.read_text(encoding="utf-8"))
        except UnicodeDecodeError as err:
            raise InvalidValueError(f"{where} is not UTF-8 text: {err}") from None
        except yaml.YAMLError as err:
            raise InvalidValueError(f"{where} is not valid YAML: {yaml_problem(err)}") from None
        if not isinstance(data, dict):
            raise InvalidValueError(
                f"{where}: expected a mapping with 'kind: module' or 'kind: connector'"
            )
        name = data.get("name", stem)
        if name != stem:
            raise InvalidValueError(
                f"{where}: name {name!r} differs from the file name {stem!r}; "
                "a template is named after its file"
            )
        if name in modules or name in connectors:
            raise InvalidValueError(f"{where}: type {name!r} is defined twice in {folder}")
        kind = data.get("kind")
        if kind == "module":
            modules[name] = _module(data, name, where, str(entry))
        elif kind == "connector":
            connectors[name] = _connector(data, name, where, str(entry))
        else:
            raise InvalidValueError(f"{where}: kind {kind!r}; allowed: module, connector")
    if not modules or not connectors:
        raise InvalidValueError(
            f"catalog folder {folder} holds {len(modules)} module and {len(connectors)} "
            "connector templates; it needs at least one of each (*.yaml files)"
        )
    log.debug("catalog %s: %d modules, %d connectors", folder, len(modules), len(connectors))
    return Catalog(str(folder), modules, connectors)


def _module(data: dict, name: str, where: str, source: str) -> ModuleTemplate:
    check_keys(data, _MODULE_KEYS, where)
    size = data.get("size")
    if size not in SIZES:
        raise InvalidValueError(f"{where}: size {size!r}; allowed: {', '.join(SIZES)}")
    sockets = _sockets(data.get("sockets"), where)
    actuated = [s for s in sockets if s.actuated]
    if len(actuated) > 1:
        raise InvalidValueError(
            f"{where}: sockets {[s.face for s in actuated]} are all actuated; a module has "
            "at most one actuated socket"
        )
    limits = None
    if actuated:
        limits = _limits(data.get("joint"), where)
    elif "joint" in data:
        raise InvalidValueError(f"{where}: 'joint' limits given but no socket is actuated")
    return ModuleTemplate(
        name,
        size,
        sockets,
        limits,
        inertial(data.get("inertial"), where, True),
        shapes(data.get("geometry"), where),
        str(data.get("description", "")),
        source,
    )


def _sockets(raw: object, where: str) -> tuple[Socket, ...]:
    """A module template's ``sockets``: face -> {distance [m], actuated}."""
    if not isinstance(raw, dict) or not raw:
        raise InvalidValueError(
            f"{where}: 'sockets' must map faces ({', '.join(FACES)}) to "
            "{distance: METRES[, actuated: revolute|prismatic]}"
        )
    sockets = []
    for face, spec in raw.items():
        if face not in FACES:
            raise InvalidValueError(
                f"{where}: socket face {face!r}; allowed: {', '.join(FACES)} (quote them in YAML)"
            )
        if not isinstance(spec, dict) or set(spec) - {"distance", "actuated"}:
            raise InvalidValueError(
                f"{where}: socket {face} must be {{distance: METRES[, actuated: "
                "revolute|prismatic]}}"
            )
        distance = number(spec.get("distance"), f"{where}: socket {face} distance", minimum=0.0)
        actuated = spec.get("actuated")
        if actuated is not None and actuated not in ACTUATIONS:
            raise InvalidValueError(
                f"{where}: socket {face} actuated {actuated!r}; allowed: "
                f"{', '.join(ACTUATIONS)} (or leave it out for a fixed socket)"
            )
        sockets.append(Socket(face, distance, actuated))
    return tuple(sockets)


def _limits(spec: object, where: str) -> JointLimits:
    """The ``joint`` limits of a module's actuated socket (rad or m; effort, velocity)."""
    if not isinstance(spec, dict) or set(spec) - {"lower", "upper", "effort", "velocity"}:
        raise InvalidValueError(
            f"{where}: an actuated module needs 'joint: {{lower, upper[, effort, "
            "velocity]}}' (rad or m)"
        )
    lower = number(spec.get("lower"), f"{where}: joint lower")
    upper = number(spec.get("upper"), f"{where}: joint upper")
    if not lower < upper:
        raise InvalidValueError(
            f"{where}: joint limits [{lower}, {upper}]; lower must be below upper"
        )
    return JointLimits(
        lower,
        upper,
        number(spec.get("effort", 100.0), f"{where}: effort", minimum=0.0),
        number(spec.get("velocity", 1.0), f"{where}: velocity", minimum=0.0),
    )


def _connector(data: dict, name: str, where: str, source: str) -> ConnectorTemplate:
    check_keys(data, _CONNECTOR_KEYS, where)
    joint = data.get("joint")
    if joint not in CONNECTOR_JOINTS:
        raise InvalidValueError(f"{where}: joint {joint!r}; allowed: {', '.join(CONNECTOR_JOINTS)}")
    joins = data.get("joins")
    if not (isinstance(joins, list) and len(joins) == 2 and all(s in SIZES for s in joins)):
        raise InvalidValueError(
            f"{where}: joins {joins!r}; give the two module sizes, e.g. [large, small]"
        )
    length = number(data.get("length", 0.0), f"{where}: length", minimum=0.0)
    return ConnectorTemplate(
        name,
        joint,
        tuple(sorted(joins)),
        length,
        inertial(data.get("inertial"), where, False),
        shapes(data.get("geometry"), where),
        str(data.get("description", "")),
        source,
    )
