"""The kinematics of a Timor assembly built from kit instances: its measured frames' poses, their
Jacobians with respect to the instance errors, and the URDF origins that carry them.

Timor's walk (:func:`modcal_pin.assembly.timor_compiler.walk`) reaches every element of the
assembly by one edge; an edge's nominal transform is a connector pose (or its inverse), a mating
``Rx(pi)``, a joint's ``poseParent`` or ``poseChild`` (or an inverse). With instance errors
(:mod:`modcal_pin.kit.timor_entries`):

* body -> connector ``P Exp(e_c)`` (connector -> body: its inverse);
* parent body -> joint ``poseParent Exp(e_j)`` (joint -> parent body: its inverse);
* a moving joint turns (or slides) what lies beyond it by ``q + s d`` about (along) its z, ``d``
  the instance's offset in the module's own sense, ``s = +1`` when the walk crosses the joint from
  its parent body and ``-1`` when from its child (Timor then moves it with the opposite sense).

The URDF origin of an edge is its transform with the errors, and, for the edge into a moving
joint, ``Mot(s d)``; so the compiled URDF's forward kinematics equal :meth:`TimorKitAssembly.poses`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..assembly.timor_assembly import TimorAssembly
from ..assembly.timor_compiler import (
    CompiledTimorAssembly,
    Node,
    compile_timor_assembly,
    edge_joint,
    element_name,
    walk,
)
from ..exceptions import InvalidValueError
from ..robot.spatial import adjoint, exp6
from .chain import UNIT, motion
from .kit_file import Kit

_RX_PI = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class _Edge:
    """One edge of the walk in instance terms: ``before`` Exp(sign e_key) ``after``, then the
    joint's motion when ``joint`` (its index among the moving joints) is set."""

    urdf_joint: str
    parent: int  # the index of the element the edge starts from (-1: the world)
    before: np.ndarray
    after: np.ndarray
    key: tuple | None = None
    sign: float = 1.0
    joint: int | None = None
    kind: str = "fixed"  # revolute, prismatic or fixed
    offset: tuple | None = None
    sense: float = 1.0


class TimorKitAssembly:
    """A Timor assembly whose every module instance has a serial: its measured frames (the
    compiled URDF's ``leaf_frames``, indexed by ``leaves``) as products of instance errors."""

    def __init__(self, compiled: CompiledTimorAssembly):
        a = compiled.assembly
        missing = [a.label(i) for i in range(len(a.modules)) if not a.serials or not a.serials[i]]
        if missing:
            raise InvalidValueError(
                f"assembly {a.name!r}: no serial for {', '.join(missing)}; a kit calibration "
                "needs the serial of every module instance (serials: {module index: serial})"
            )
        self.compiled, self.assembly = compiled, a
        self.joint_names = compiled.movable_joints
        start, walked = walk(a)
        nodes = [start] + [child for _, child, _ in walked]
        index = {node: k for k, node in enumerate(nodes)}
        root = _Edge(f"{element_name(a, start)}_joint", -1, a.base_pose @ _RX_PI, np.eye(4))
        self.edges = (root,) + tuple(
            self._edge(parent, child, T, index[parent]) for parent, child, T in walked
        )
        names = {element_name(a, n): k for k, n in enumerate(nodes)}
        self.leaf_nodes = tuple(names[f] for f in compiled.leaf_frames)
        self.leaves = tuple(range(len(self.leaf_nodes)))

    def _edge(self, parent: Node, child: Node, T: np.ndarray, at: int) -> _Edge:
        a = self.assembly
        name = edge_joint(a, parent, child, T).name
        serial = str(a.serials[child[1]])
        if parent[0] == "body" and child[0] == "connector":
            return _Edge(name, at, T, np.eye(4), ("timor_connector", serial, child[2]))
        if parent[0] == "connector" and child[0] == "body":
            return _Edge(name, at, np.eye(4), T, ("timor_connector", serial, parent[2]), -1.0)
        if child[0] == "joint":
            joint = next(j for j in a.modules[child[1]].joints if j.id == child[2])
            forward = joint.parent == parent[2]
            key = ("timor_joint", serial, joint.id) if forward else None
            edge = _Edge(name, at, T, np.eye(4), key)
            if joint.type in ("revolute", "prismatic", "continuous"):
                kind = "prismatic" if joint.type == "prismatic" else "revolute"
                return _Edge(
                    name,
                    at,
                    T,
                    np.eye(4),
                    key,
                    1.0,
                    self.joint_names.index(name),
                    kind,
                    ("timor_offset", serial, joint.id),
                    1.0 if forward else -1.0,
                )
            return edge
        if parent[0] == "joint" and child[0] == "body":
            joint = next(j for j in a.modules[parent[1]].joints if j.id == parent[2])
            if joint.parent == child[2]:  # crossed from the child body: poseParent inverted
                return _Edge(name, at, np.eye(4), T, ("timor_joint", serial, joint.id), -1.0)
        return _Edge(name, at, T, np.eye(4))

    def types(self) -> dict[str, str]:
        """{serial: module ID} of the instances this assembly uses."""
        return {str(s): m.id for s, m in zip(self.assembly.serials, self.assembly.modules)}

    def parameter_keys(self) -> list[tuple]:
        """The instance parameters on the way from the base to the measured frames (walk order)."""
        used: set[int] = set()
        for node in self.leaf_nodes:
            while node >= 0 and node not in used:
                used.add(node)
                node = self.edges[node].parent
        keys = []
        for k in sorted(used):
            e = self.edges[k]
            keys += [key for key in (e.key, e.offset) if key is not None]
        return list(dict.fromkeys(keys))

    def prismatic(self) -> set:
        """The offset keys of the sliding joints."""
        return {e.offset for e in self.edges if e.kind == "prismatic"}

    def _factors(self, e: _Edge, kit: Kit, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The edge's transform (N, 4, 4) with its error, and with the joint's motion after it."""
        T = e.before @ e.after
        if e.key is not None:
            E = exp6(kit.timor_twist(e.key))
            T = e.before @ (E if e.sign > 0 else np.linalg.inv(E)) @ e.after
        T = np.broadcast_to(T, (len(values), 4, 4))
        if e.joint is None:
            return T, T
        q = values[:, e.joint] + e.sense * kit.timor_offset(e.offset)
        return T, T @ motion(e.kind, q)

    def poses(self, kit: Kit, values: np.ndarray) -> list[np.ndarray]:
        """Every element's pose (N, 4, 4) in the world at joint ``values`` (N, J), walk order."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        out: list[np.ndarray] = []
        for e in self.edges:
            _, T = self._factors(e, kit, values)
            out.append(T if e.parent < 0 else out[e.parent] @ T)
        return out

    def module_poses(self, kit: Kit, values: np.ndarray) -> dict[int, np.ndarray]:
        """Each measured frame's pose (N, 4, 4) in the world, by its index in ``leaves``."""
        poses = self.poses(kit, values)
        return {k: poses[node] for k, node in zip(self.leaves, self.leaf_nodes)}

    def jacobian(self, kit: Kit, values: np.ndarray, leaf: int, columns: dict) -> np.ndarray:
        """The local-frame Jacobian (N, 6, n) of measured frame ``leaf``: ``T Exp(J dx)`` is its
        pose after the kit update ``dx`` (each twist right-multiplied on its error, offsets
        added); ``columns`` maps parameter keys to their first column."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        n = 1 + max(c + (0 if key[0] == "timor_offset" else 5) for key, c in columns.items())
        poses = self.poses(kit, values)
        T_inv = np.linalg.inv(poses[self.leaf_nodes[leaf]])
        J = np.zeros((len(values), 6, n))
        node = self.leaf_nodes[leaf]
        while node >= 0:
            e = self.edges[node]
            W = np.eye(4) if e.parent < 0 else poses[e.parent]
            if e.key is not None and e.key in columns:
                at = W @ e.before @ (exp6(kit.timor_twist(e.key)) if e.sign > 0 else np.eye(4))
                c = columns[e.key]
                J[:, :, c : c + 6] += e.sign * adjoint(T_inv @ at)
            if e.offset is not None and e.offset in columns:
                at = W @ self._factors(e, kit, values)[0]
                J[:, :, columns[e.offset]] += e.sense * adjoint(T_inv @ at) @ UNIT[e.kind]
            node = e.parent
        return J

    def urdf_origins(self, kit: Kit) -> dict[str, np.ndarray]:
        """The URDF ``<origin>`` of every edge the kit changes: its transform with the errors,
        and ``Mot(s d)`` on the edge into a moving joint."""
        origins = {}
        zero = np.zeros((1, len(self.joint_names)))
        for e in self.edges:
            T = self._factors(e, kit, zero)[0][0]
            if e.joint is not None:
                T = T @ motion(e.kind, np.array([e.sense * kit.timor_offset(e.offset)]))[0]
            if not np.array_equal(T, e.before @ e.after):
                origins[e.urdf_joint] = T
        return origins


def compile_timor_with_kit(
    assembly: TimorAssembly, kit: Kit
) -> tuple[CompiledTimorAssembly, TimorKitAssembly]:
    """The URDF of ``assembly`` with the instance errors of ``kit`` (a zero kit gives the nominal
    URDF to the bit); every serial's module must agree with the kit's."""
    nominal = compile_timor_assembly(assembly)
    kit_assembly = TimorKitAssembly(nominal)
    for serial, kind in kit_assembly.types().items():
        known = kit.type_of(serial)
        if known is not None and known != kind:
            raise InvalidValueError(
                f"serial {serial!r} is module {kind} in assembly {assembly.name!r} but {known} in "
                "the kit; one serial is one physical instance"
            )
    origins = kit_assembly.urdf_origins(kit)
    return (compile_timor_assembly(assembly, origins) if origins else nominal), kit_assembly
