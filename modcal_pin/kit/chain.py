"""The kinematics of an assembly built from kit instances: dyads composed from socket, connector and
joint-offset errors, module poses, their Jacobians, and the URDF origins that reproduce them.

Frames (docs/kit.md). A module's **socket frame** on face ``a`` has its origin on the face (at the
socket distance ``h`` along ``a`` from the module centre), ``z = a`` outward and ``x`` a fixed
reference per face: ``+y`` for the x faces, ``+z`` for the y faces, ``+x`` for the z faces. A
**port frame** is the socket frame turned about ``z`` so that ``x`` is the port's orientation ``b``.
With instance errors, socket ``s`` of a module is at ``S_s Exp(e_s)``; the connector frame is the
parent's port frame moved the connector length along ``z``, and its error ``Exp(e_k)`` is
right-multiplied there. The child's port frame is the connector frame turned half a turn about
``x`` (the faces mate, orientations agree). The joint turns (or slides) the driving module's
actuated socket about its own ``z`` by ``q + joint_offset``. So a dyad is::

    T_parent_child(q) = X(q) K C(q)^-1,   X = S_p Exp(e_p) Rz(t_p) [Mot(q + d)],
                                           K = Tz(l) Exp(e_k) Rx(pi),
                                           C = S_c Exp(e_c) Rz(t_c) [Mot(q + d)]

(``Mot`` on the driving end only). With no errors this is the compiler's ``T0 Exp(twist q)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..assembly.aim import Port
from ..assembly.catalog import Catalog
from ..assembly.compiler import CompiledAssembly
from ..exceptions import InvalidValueError
from ..robot.spatial import adjoint, exp6
from .kit_file import TWIST, Kit

REFERENCE = {
    "x": np.array([0.0, 1.0, 0.0]),
    "y": np.array([0.0, 0.0, 1.0]),
    "z": np.array([1.0, 0.0, 0.0]),
}
FLIP = np.diag([1.0, -1.0, -1.0, 1.0])  # half a turn about x
UNIT = {
    "revolute": np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
    "prismatic": np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
}


def socket_frame(face: str, distance: float) -> np.ndarray:
    """The nominal socket frame (4, 4) of ``face`` (``+x`` .. ``-z``) in the module frame [m]."""
    a = Port(face, "+x" if face[1] != "x" else "+y").a
    x = REFERENCE[face[1]]
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(a, x), a])
    T[:3, 3] = distance * a
    return T


def port_turn(port: Port) -> np.ndarray:
    """Rz(t) (4, 4) turning the socket frame of ``port.socket`` so that its x is ``port.b``."""
    x, z = REFERENCE[port.socket[1]], port.a
    b = port.b
    c, s = float(b @ x), float(b @ np.cross(z, x))
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def motion(kind: str, amount: np.ndarray) -> np.ndarray:
    """Rz(amount) or Tz(amount) (N, 4, 4) for the actuated socket's ``kind`` of motion."""
    amount = np.asarray(amount, dtype=float)
    T = np.tile(np.eye(4), (amount.size, 1, 1))
    if kind == "revolute":
        c, s = np.cos(amount), np.sin(amount)
        T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    else:
        T[:, 2, 3] = amount
    return T


@dataclass(frozen=True)
class KitDyad:
    """One column of an assembly in instance terms: the sockets ``(serial, face)`` at its parent and
    child ends, the connector's serial, and which end drives it (None for a fixed connector)."""

    name: str
    parent: int
    child: int
    parent_socket: tuple[str, str]
    child_socket: tuple[str, str]
    connector: str
    kind: str  # revolute, prismatic or fixed
    driver: str | None  # "parent", "child" or None
    S_p: np.ndarray
    X_turn: np.ndarray
    S_c: np.ndarray
    C_turn: np.ndarray
    length: float

    @property
    def driver_serial(self) -> str | None:
        return (
            None
            if self.driver is None
            else (self.parent_socket if self.driver == "parent" else self.child_socket)[0]
        )


class KitAssembly:
    """An assembly whose every module and connector has a serial, with its dyads in instance
    terms."""

    def __init__(self, compiled: CompiledAssembly, catalog: Catalog):
        a = compiled.assembly
        missing = [a.modules[i] for i, s in enumerate(a.module_serials) if not s] + [
            a.joints[j] for j, s in enumerate(a.joint_serials) if not s
        ]
        if missing:
            raise InvalidValueError(
                f"assembly {a.name!r}: {', '.join(missing)} have no serial; a kit calibration "
                "needs the serial of every module and connector"
            )
        self.compiled, self.assembly = compiled, a
        self.joint_names = compiled.movable_joints
        dyads = []
        for j, d in enumerate(compiled.dyads):
            parent, child = a.ends(j)
            mp, mc = catalog.module(a.module_types[parent]), catalog.module(a.module_types[child])
            pp, pc = a.port(parent, j), a.port(child, j)
            driver = None
            if d.type != "fixed":
                driver = "parent" if mp.socket(pp.socket).actuated else "child"
            dyads.append(
                KitDyad(
                    d.name,
                    parent,
                    child,
                    (str(a.module_serials[parent]), pp.socket),
                    (str(a.module_serials[child]), pc.socket),
                    str(a.joint_serials[j]),
                    d.type,
                    driver,
                    socket_frame(pp.socket, mp.socket(pp.socket).distance),
                    port_turn(pp),
                    socket_frame(pc.socket, mc.socket(pc.socket).distance),
                    port_turn(pc),
                    catalog.connector(a.joint_types[j]).length,
                )
            )
        self.dyads = tuple(dyads)
        self.incoming = {d.child: d for d in dyads}
        self.leaves = tuple(a.leaves)

    def types(self) -> dict[str, str]:
        """{serial: type} of the instances this assembly uses."""
        a = self.assembly
        return {
            **{str(s): t for s, t in zip(a.module_serials, a.module_types)},
            **{str(s): t for s, t in zip(a.joint_serials, a.joint_types)},
        }

    def parameter_keys(self) -> list[tuple]:
        """The instance parameters of the dyads: sockets, joint offsets and connectors."""
        keys: list = []
        for d in self.dyads:
            keys += [("socket", *d.parent_socket), ("socket", *d.child_socket)]
            if d.driver is not None:
                keys.append(("offset", d.driver_serial))
            keys.append(("connector", d.connector))
        return keys

    def prismatic(self) -> set:
        """The offset keys of the sliding joints."""
        return {("offset", d.driver_serial) for d in self.dyads if d.kind == "prismatic"}

    # -- the dyads ---------------------------------------------------------------------------------
    def _ends(self, d: KitDyad, kit: Kit, q: np.ndarray):
        """X(q), K, C(q) (N, 4, 4) of dyad ``d`` at joint values ``q`` (N,)."""
        n = len(q)
        X = np.broadcast_to(d.S_p @ exp6(kit.socket_error(*d.parent_socket)) @ d.X_turn, (n, 4, 4))
        C = np.broadcast_to(d.S_c @ exp6(kit.socket_error(*d.child_socket)) @ d.C_turn, (n, 4, 4))
        K = _tz(d.length) @ exp6(kit.connector_error(d.connector)) @ FLIP
        if d.driver is not None:
            moved = motion(d.kind, q + kit.joint_offset(d.driver_serial))
            if d.driver == "parent":
                X = X @ moved
            else:
                C = C @ moved
        return X, np.broadcast_to(K, (n, 4, 4)), C

    def module_poses(self, kit: Kit, values: np.ndarray) -> dict[int, np.ndarray]:
        """Each module's pose (N, 4, 4) in the base module's frame at chain-joint ``values``
        (N, J)."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        n = len(values)
        poses = {0: np.tile(np.eye(4), (n, 1, 1))}
        for row in self.assembly.order[1:]:
            d = self.incoming[row]
            q = values[:, self.joint_names.index(d.name)] if d.kind != "fixed" else np.zeros(n)
            X, K, C = self._ends(d, kit, q)
            poses[row] = poses[d.parent] @ X @ K @ np.linalg.inv(C)
        return poses

    def path(self, row: int) -> list[KitDyad]:
        """The dyads from the base to module ``row``."""
        out = []
        while row in self.incoming:
            out.append(self.incoming[row])
            row = self.incoming[row].parent
        return out[::-1]

    def jacobian(self, kit: Kit, values: np.ndarray, leaf: int, columns: dict) -> np.ndarray:
        """The local-frame Jacobian (N, 6, n) of module ``leaf``'s pose: ``T Exp(J dx)`` is the pose
        after the kit update ``dx`` (each twist right-multiplied on its error, offsets added).
        ``columns`` maps ("socket", serial, face), ("offset", serial), ("connector", serial) to the
        first column of that parameter."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        n_params = 1 + max(c + (0 if key[0] == "offset" else 5) for key, c in columns.items())
        poses = self.module_poses(kit, values)
        T_inv = np.linalg.inv(poses[leaf])
        J = np.zeros((len(values), 6, n_params))

        def add(key, W, sign, unit=None):
            ad = sign * adjoint(T_inv @ W)
            c = columns[key]
            if unit is None:
                J[:, :, c : c + 6] += ad
            else:
                J[:, :, c] += ad @ unit

        for d in self.path(leaf):
            q = (
                values[:, self.joint_names.index(d.name)]
                if d.kind != "fixed"
                else np.zeros(len(values))
            )
            M_p, M_c = poses[d.parent], poses[d.child]
            X, K, C = self._ends(d, kit, q)
            add(
                ("socket", *d.parent_socket),
                M_p @ d.S_p @ exp6(kit.socket_error(*d.parent_socket)),
                1.0,
            )
            add(
                ("socket", *d.child_socket),
                M_c @ d.S_c @ exp6(kit.socket_error(*d.child_socket)),
                -1.0,
            )
            add(
                ("connector", d.connector),
                M_p @ X @ _tz(d.length) @ exp6(kit.connector_error(d.connector)),
                1.0,
            )
            if d.driver == "parent":
                add(("offset", d.driver_serial), M_p @ X, 1.0, UNIT[d.kind])
            elif (
                d.driver == "child"
            ):  # C(q)^-1 = Mot(-(q + d)) ...: the offset acts after the connector
                add(
                    ("offset", d.driver_serial),
                    M_p @ X @ K @ _unmoved(d, kit, q),
                    -1.0,
                    UNIT[d.kind],
                )
        return J


def _unmoved(d: KitDyad, kit: Kit, q: np.ndarray) -> np.ndarray:
    """``Mot(-(q + d))`` (N, 4, 4): where a child-driven dyad's offset acts, after the connector."""
    return motion(d.kind, -(q + kit.joint_offset(d.driver_serial)))


def _tz(length: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = length
    return T


def parameter_names(key: tuple) -> list[str]:
    """The names of a kit parameter's components (``R-001.+z.dx`` .., ``R-001.joint_offset``,
    ``J-001.dx`` ..)."""
    if key[0] == "socket":
        return [f"{key[1]}.{key[2]}.{c}" for c in TWIST]
    if key[0] == "offset":
        return [f"{key[1]}.joint_offset"]
    return [f"{key[1]}.{c}" for c in TWIST]


def urdf_origins(kit_assembly: KitAssembly, kit: Kit) -> dict[str, np.ndarray]:
    """The URDF ``<origin>`` of every joint (and end-effector joint) whose kinematics the kit
    changes.

    A URDF moves each joint about an axis through its child link's origin, so the child link
    frame is the module frame ``M`` corrected by ``D``: ``L = M D``, with ``D`` chosen so that the
    joint's axis (as the errors place it in the child module) passes through ``L``'s origin along
    the nominal axis. Joint origins are then ``O = D_parent^-1 X Mot(d) Y0`` (the parent drives),
    ``D_parent^-1 X K Mot(-d) C0^-1`` (the child drives) or ``D_parent^-1 X K C^-1`` (fixed),
    with ``Y0 = K0 C0^-1`` nominal; an end-effector joint gets ``D_leaf^-1``, so the measured
    frame is the module frame itself. Joints the kit leaves unchanged are not listed (their
    nominal origin stays exact)."""
    D: dict[int, np.ndarray] = {0: np.eye(4)}
    origins = {}
    a = kit_assembly.assembly
    for row in a.order[1:]:
        d = kit_assembly.incoming[row]
        parent_side = bool(np.any(kit.socket_error(*d.parent_socket)))
        child_side = bool(np.any(kit.socket_error(*d.child_socket)))
        connector = bool(np.any(kit.connector_error(d.connector)))
        offset = kit.joint_offset(d.driver_serial) if d.driver else 0.0
        moved_parent = row != 0 and not _is_identity(D[d.parent])
        # what lies between the joint's axis and the child's frame goes into the child's link frame
        corrected = {"parent": connector or child_side, "child": child_side, None: False}[d.driver]
        changes_origin = (
            moved_parent
            or parent_side
            or offset != 0.0
            or {"parent": False, "child": connector, None: connector or child_side}[d.driver]
        )
        D[row] = np.eye(4)
        if not (corrected or changes_origin):
            continue
        X, K, C = (m[0] for m in kit_assembly._ends(d, kit, np.zeros(1)))
        K0, C0 = _tz(d.length) @ FLIP, d.S_c @ d.C_turn
        unmove = motion(d.kind, np.array([-offset]))[0] if d.driver else np.eye(4)
        if d.driver == "parent":  # X holds Mot(d)
            D[row] = (
                np.linalg.inv(K @ np.linalg.inv(C)) @ K0 @ np.linalg.inv(C0)
                if corrected
                else np.eye(4)
            )
            origin = X @ K0 @ np.linalg.inv(C0)
        elif d.driver == "child":  # C holds Mot(d): take it out to find the fixed link correction
            D[row] = C @ unmove @ np.linalg.inv(C0) if corrected else np.eye(4)
            origin = X @ K @ unmove @ np.linalg.inv(C0)
        else:
            origin = X @ K @ np.linalg.inv(C)
        if changes_origin:
            origins[d.name] = np.linalg.inv(D[d.parent]) @ origin
    for row in kit_assembly.leaves:
        if not _is_identity(D[row]):
            origins[f"{a.modules[row]}_ee_joint"] = np.linalg.inv(D[row])
    return origins


def _is_identity(T: np.ndarray) -> bool:
    return bool(np.array_equal(T, np.eye(4)))
