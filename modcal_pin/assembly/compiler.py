"""Compile an :class:`~modcal_pin.assembly.aim.Assembly` with a module catalog into dyads, URDF.

The tree is traversed from the base (row 0). For each joint with parent port ``(a_p, b_p)`` and
child port ``(a_c, b_c)`` the port-vector rule (docs/math.md, 'The AIM and the port-vector rule')
gives the dyad

* rotation ``R`` of the child frame in the parent frame: ``R a_c = -a_p`` (the faces mate) and
  ``R b_c = b_p`` (the connector orientations coincide);
* child centre at ``(h_p + h_c + l) a_p`` from the parent centre, ``h`` the centre-to-socket
  distances of the two sockets and ``l`` the connector's length (0 in the packaged catalog);
* twist in the child frame: ``(0, -a_c)`` for ``Jr`` (revolute), ``(-a_c, 0)`` for ``Jp``
  (prismatic), 0 for the virtual ``Jv`` (fixed); the axis passes through the child origin.

A ``Jr``/``Jp`` connector is fastened to the actuated socket (the ``+z`` face of an ``Lr``/``Lp``
module) at exactly one end; that end may be the parent (as in all of the paper's examples) or the
child (a module mounted the other way round): the same rule holds, joint motion being the motion of
the child relative to the parent. A ``Jv`` joins two fixed sockets; an actuated socket under a
``Jv`` is an error (use a cubic module ``Lc`` for a rigid link). Joint limits, effort and velocity
come from the actuated module's template. A connector's geometry and mass ride with the module on
its fixed-socket end (for ``Jv``, the child). Names: see :mod:`modcal_pin.assembly.aim_files`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import InvalidValueError, UnknownNameError
from .aim import EE_JOINT, EE_LINK, Assembly, Port
from .aim_files import load_assembly
from .catalog import Catalog, ConnectorTemplate, ModuleTemplate, load_catalog
from .timor_compiler import CompiledTimorAssembly, compile_timor_assembly
from .timor_files import is_timor_assembly, load_timor_assembly, read_assembly_file
from .timor_set import is_module_set
from .urdf_writer import Inertial, JointSpec, LinkSpec, Shape, urdf_document

URDF_JOINT = {"revolute": "revolute", "prismatic": "prismatic", "fixed": "fixed"}


@dataclass(frozen=True, eq=False)
class Dyad:
    """One joint of the assembly: ``T0`` = T_parent_child(0) (4, 4) [m] and ``twist`` (v, w) in the
    child frame (unit; zero for a fixed joint); ``type`` is the URDF type and ``connector`` the AIM
    type; ``lower``/``upper`` (rad or m), ``effort`` and ``velocity`` come from the driving
    module's template."""

    name: str
    type: str
    connector: str
    parent: str
    child: str
    parent_port: Port
    child_port: Port
    T0: np.ndarray = field(repr=False)
    twist: np.ndarray
    lower: float = 0.0
    upper: float = 0.0
    effort: float = 0.0
    velocity: float = 0.0

    def __post_init__(self):
        for attr in ("T0", "twist"):
            value = np.array(getattr(self, attr), dtype=float)
            value.setflags(write=False)
            object.__setattr__(self, attr, value)


@dataclass(frozen=True, eq=False)
class CompiledAssembly:
    """The compiled assembly: ``urdf`` text, ``dyads`` in column order, ``leaf_frames`` (one
    end-effector link per leaf module, in row order), ``links`` (module links in row order) and the
    catalog folder used."""

    assembly: Assembly
    urdf: str = field(repr=False)
    dyads: tuple[Dyad, ...] = field(repr=False)
    leaf_frames: tuple[str, ...]
    links: tuple[str, ...]
    catalog_folder: str = ""

    @property
    def movable_joints(self) -> tuple[str, ...]:
        """Names of the revolute and prismatic joints, in column order."""
        return tuple(d.name for d in self.dyads if d.type != "fixed")

    def dyad(self, name: str) -> Dyad:
        for d in self.dyads:
            if d.name == name:
                return d
        raise UnknownNameError(
            f"unknown joint {name!r}; joints: {', '.join(d.name for d in self.dyads)}"
        )


def aim_to_urdf(path, catalog_dir=None) -> CompiledAssembly | CompiledTimorAssembly:
    """Load an assembly file (or mapping) and compile it with the catalog in ``catalog_dir``
    (default: the packaged one).

    An AIM compiles with a folder of URDF templates; a Timor assembly (``moduleOrder``, or our
    keyed form naming connectors, see :mod:`modcal_pin.assembly.timor_files`) with a Timor module
    set (a ``modules.json`` or its folder; default: timor-python's sample set it names).
    Errors in the file name it (``robot.yaml: column 2 (e2, Jr1): ...``)."""
    data = path if isinstance(path, Mapping) else read_assembly_file(path)
    if is_timor_assembly(data) or is_module_set(catalog_dir):
        return _timor_to_urdf(path, data, catalog_dir)
    assembly, catalog = load_assembly(path), load_catalog(catalog_dir)
    try:
        return compile_assembly(assembly, catalog)
    except (InvalidValueError, UnknownNameError) as err:
        if isinstance(path, Mapping):
            raise
        raise type(err)(f"{path}: {err}") from None


def _timor_to_urdf(path, data: Mapping, catalog_dir) -> CompiledTimorAssembly:
    if not is_timor_assembly(data):
        raise InvalidValueError(
            f"{path}: the catalog {catalog_dir} is a Timor module set, so the assembly must be "
            "Timor's (moduleSet, moduleOrder, moduleConnection) or the keyed form naming "
            "connectors (moduleSet, modules, connections); port-vector AIMs need URDF templates"
        )
    try:
        return compile_timor_assembly(load_timor_assembly(path, catalog_dir))
    except (InvalidValueError, UnknownNameError) as err:
        if isinstance(path, Mapping):
            raise
        raise type(err)(f"{path}: {err}") from None


def compile_assembly(
    assembly: Assembly,
    catalog: Catalog | None = None,
    origins: Mapping[str, np.ndarray] | None = None,
) -> CompiledAssembly:
    """Dyads and URDF of ``assembly`` with ``catalog`` (default: the packaged catalog). ``origins``
    {URDF joint name: T (4, 4)} replaces the nominal ``<origin>`` of those joints in the URDF (the
    dyads stay nominal): how a kit calibration's instance errors are written."""
    if not isinstance(assembly, Assembly):
        raise InvalidValueError(
            f"compile_assembly needs an Assembly (see load_assembly), not a "
            f"{type(assembly).__name__}"
        )
    catalog = catalog if catalog is not None else load_catalog()
    modules = [
        catalog.module(t, assembly.row_label(i)) for i, t in enumerate(assembly.module_types)
    ]
    connectors = [
        catalog.connector(t, assembly.column_label(j)) for j, t in enumerate(assembly.joint_types)
    ]
    riders: dict[int, list[tuple[ConnectorTemplate, Port, ModuleTemplate]]] = {
        i: [] for i in range(len(modules))
    }
    dyads = []
    for j, connector in enumerate(connectors):
        parent, child = ends = assembly.ends(j)
        driver = _check_joint(assembly, catalog, modules, connector, j, ends)
        dyads.append(_dyad(assembly, modules, connector, j, ends, driver))
        rider = child if driver in (None, parent) else parent
        riders[rider].append((connector, assembly.port(rider, j), modules[rider]))
    links = [
        LinkSpec(assembly.modules[i], *_link_body(modules[i], riders[i]))
        for i in range(len(modules))
    ]
    origins = origins or {}
    joints = [_joint_spec(d, origins.get(d.name, d.T0)) for d in dyads]
    leaf_frames = _add_leaf_frames(assembly, links, joints, origins)
    title = assembly.name.replace("--", "- -")  # XML comments cannot hold "--"
    comment = (
        f"generated by modcal_pin from the AIM '{title}' with the catalog "
        f"{Path(str(catalog.folder)).name}/: links are modules (rows), joints are AIM columns, "
        "<leaf>_ee are end-effector frames"
    )
    text = urdf_document(assembly.name, links, joints, comment)
    return CompiledAssembly(
        assembly,
        text,
        tuple(dyads),
        tuple(leaf_frames),
        tuple(assembly.modules),
        str(catalog.folder),
    )


def _joint_spec(d: Dyad, origin: np.ndarray) -> JointSpec:
    """The URDF joint of a dyad, at ``origin`` (4, 4)."""
    return JointSpec(
        d.name,
        URDF_JOINT[d.type],
        d.parent,
        d.child,
        origin,
        _axis(d),
        d.lower,
        d.upper,
        d.effort,
        d.velocity,
    )


def _add_leaf_frames(
    assembly: Assembly,
    links: list[LinkSpec],
    joints: list[JointSpec],
    origins: Mapping[str, np.ndarray],
) -> list[str]:
    """Append each leaf module's end-effector link and fixed joint; returns the link names."""
    leaf_frames = []
    for i in assembly.leaves:
        module = assembly.modules[i]
        leaf_frames.append(EE_LINK.format(module))
        links.append(LinkSpec(EE_LINK.format(module)))
        joints.append(
            JointSpec(
                EE_JOINT.format(module),
                "fixed",
                module,
                EE_LINK.format(module),
                origins.get(EE_JOINT.format(module), np.eye(4)),
            )
        )
    return leaf_frames


# -- checks and the port-vector rule ---------------------------------------------------------------
def _check_joint(
    assembly: Assembly,
    catalog: Catalog,
    modules,
    connector: ConnectorTemplate,
    j: int,
    ends: tuple[int, int],
) -> int | None:
    """Check one column against the catalog; returns the row whose actuated socket drives it (or
    None)."""
    column = assembly.column_label(j)
    parent, child = ends
    sockets = []
    for i in ends:
        port, module = assembly.port(i, j), modules[i]
        socket = module.find_socket(port.socket)
        if socket is None:
            raise InvalidValueError(
                f"{assembly.row_label(i)}, {column}: module type {module.name} has no socket "
                f"{port.socket}; its sockets: {', '.join(module.faces)}"
            )
        sockets.append(socket)
    sizes = tuple(modules[i].size for i in ends)
    if tuple(sorted(sizes)) != connector.joins:
        fitting = catalog.connectors_for(connector.joint, sizes)
        raise InvalidValueError(
            f"{column}: connector {connector.name} joins a {connector.joins[0]} and a "
            f"{connector.joins[1]} module, but {assembly.row_label(parent)} is {sizes[0]} and "
            f"{assembly.row_label(child)} is {sizes[1]}; "
            f"allowed here: {', '.join(fitting) or 'no connector of the catalog'} "
            "(suffix 1 large-large, 2 adapter large-small, 3 small-small)"
        )
    described = "; ".join(
        f"{assembly.row_label(i)} socket {assembly.port(i, j).socket} is "
        f"{s.actuated + ' (actuated)' if s.actuated else 'fixed'}"
        for i, s in zip(ends, sockets)
    )
    actuated = [i for i, s in zip(ends, sockets) if s.actuated]
    if connector.actuation is None:
        if actuated:
            raise InvalidValueError(
                f"{column}: {connector.name} is a virtual (fixed) connector, so both of its "
                f"sockets must be fixed, but {described}; fasten a Jr/Jp connector to an actuated "
                "socket, or use a fixed socket"
            )
        return None
    kind = connector.actuation
    drivers = [i for i, s in zip(ends, sockets) if s.actuated == kind]
    if len(actuated) != 1 or len(drivers) != 1:
        where = (
            "the rotating socket (+z) of a revolute module Lr"
            if kind == "revolute"
            else "the translating socket (+z) of a prismatic module Lp"
        )
        raise InvalidValueError(
            f"{column}: {connector.name} makes a {kind} joint, so exactly one of its ends must be "
            f"{where} and the "
            f"other a fixed socket, but {described}"
        )
    return drivers[0]


def _frame(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.column_stack([a, b, np.cross(a, b)])


def _dyad(
    assembly: Assembly,
    modules,
    connector: ConnectorTemplate,
    j: int,
    ends: tuple[int, int],
    driver: int | None,
) -> Dyad:
    parent, child = ends
    port_p, port_c = assembly.port(parent, j), assembly.port(child, j)
    a_p, b_p, a_c, b_c = port_p.a, port_p.b, port_c.a, port_c.b
    T0 = np.eye(4)
    T0[:3, :3] = _frame(-a_p, b_p) @ _frame(a_c, b_c).T
    h_p = modules[parent].socket(port_p.socket).distance
    h_c = modules[child].socket(port_c.socket).distance
    T0[:3, 3] = (
        round(h_p + h_c + connector.length, 12) * a_p
    )  # picometres: 0.3375 + 0.1375 -> 0.475
    T0 += 0.0  # no negative zeros
    twist = np.zeros(6)
    lower = upper = effort = velocity = 0.0
    if connector.joint == "revolute":
        twist[3:] = -a_c
    elif connector.joint == "prismatic":
        twist[:3] = -a_c
    if driver is not None:
        limits = modules[driver].limits
        lower, upper, effort, velocity = limits.lower, limits.upper, limits.effort, limits.velocity
    return Dyad(
        assembly.joints[j],
        connector.joint,
        connector.name,
        assembly.modules[parent],
        assembly.modules[child],
        port_p,
        port_c,
        T0,
        twist + 0.0,
        lower,
        upper,
        effort,
        velocity,
    )


def _axis(d: Dyad) -> tuple[float, ...]:
    axis = d.twist[3:] if d.type == "revolute" else d.twist[:3]
    return tuple(float(v) for v in axis) if np.any(axis) else (0.0, 0.0, 1.0)


# -- link geometry and mass ------------------------------------------------------------------------
def _link_body(module: ModuleTemplate, riders) -> tuple[tuple[Shape, ...], Inertial | None]:
    """The module's shapes and inertial plus those of the connectors riding on it, in the module
    frame."""
    shapes = list(module.shapes)
    parts = [(module.inertial, np.eye(4))] if module.inertial is not None else []
    for connector, port, _ in riders:
        mount = np.eye(4)
        mount[:3, :3] = np.column_stack(
            [port.b, np.cross(port.a, port.b), port.a]
        )  # x = b, z = a (outward)
        mount[:3, 3] = module.socket(port.socket).distance * port.a
        shapes += [Shape(s.kind, s.size, mount @ s.origin, s.rgba) for s in connector.shapes]
        if connector.inertial is not None and connector.inertial.mass > 0:
            parts.append((connector.inertial, mount))
    return tuple(shapes), _combine(parts)


def _combine(parts) -> Inertial | None:
    """Mass, centre of mass and inertia about it of rigidly joined bodies (each placed by a
    transform)."""
    parts = [(i, T) for i, T in parts if i is not None]
    if not parts:
        return None
    mass = sum(i.mass for i, _ in parts)
    if len(parts) == 1 and np.allclose(parts[0][1], np.eye(4)):
        return parts[0][0]
    if mass <= 0:
        return Inertial(0.0, (0.0, 0.0, 0.0), np.zeros((3, 3)))
    coms = [T[:3, :3] @ np.asarray(i.com, dtype=float) + T[:3, 3] for i, T in parts]
    com = sum(i.mass * c for (i, _), c in zip(parts, coms)) / mass
    inertia = np.zeros((3, 3))
    for (i, T), c in zip(parts, coms):
        R, r = T[:3, :3], c - com
        inertia += R @ np.asarray(i.inertia, dtype=float) @ R.T + i.mass * (
            r @ r * np.eye(3) - np.outer(r, r)
        )
    return Inertial(float(mass), tuple(float(v) for v in com), inertia)
