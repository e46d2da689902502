"""The AIM as a value: port vectors and the immutable, validated :class:`Assembly`.

Rows are link modules (row 0 is the base), columns are joints; ``ports[row][column]`` is the port
vector ``(a,b)`` of the socket the joint is fastened to, or None. Constructing an
:class:`Assembly` checks the structure (shape, two entries per column, one connector per socket,
a tree reaching every module from the base, the generated names free) and derives the tree.
Files are read by :mod:`modcal_pin.assembly.aim_files`; the catalog-dependent checks and the URDF
are in :mod:`modcal_pin.assembly.compiler`.
"""

from __future__ import annotations

import re
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import InvalidValueError, counted

AXES = ("x", "y", "z")
PORT_HELP = (
    "'(a,b)' with a, b in x, -x, y, -y, z, -z and a perpendicular to b, e.g. '(z,-y)'; "
    "0 for no connection"
)
NAME_PATTERN = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")
SERIAL_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
EE_LINK, EE_JOINT = "{}_ee", "{}_ee_joint"
_PORT = re.compile(r"^\(\s*([+-]?)\s*([xyz])\s*,\s*([+-]?)\s*([xyz])\s*\)$", re.IGNORECASE)
_AXIS = re.compile(r"^\s*([+-]?)\s*([xyz])\s*$", re.IGNORECASE)


# -- port vectors ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Port:
    """A port vector: ``socket`` (face normal) and ``orientation``, each ``+x`` .. ``-z``."""

    socket: str
    orientation: str

    def __str__(self) -> str:
        return f"({self.socket.lstrip('+')},{self.orientation.lstrip('+')})"

    @property
    def a(self) -> np.ndarray:
        return _unit(self.socket)

    @property
    def b(self) -> np.ndarray:
        return _unit(self.orientation)


def _unit(face: str) -> np.ndarray:
    v = np.zeros(3)
    v[AXES.index(face[1])] = 1.0 if face[0] == "+" else -1.0
    return v


def parse_port(value, where: str = "") -> Port | None:
    """A :class:`Port` from ``"(a,b)"`` (or a pair ``[a, b]``); None for ``0``, ``"0"`` or null."""
    prefix = f"{where}: " if where else ""
    if (
        value is None
        or (isinstance(value, (int, float)) and not isinstance(value, bool) and value == 0)
        or (isinstance(value, str) and value.strip() == "0")
    ):
        return None
    parts = None
    if isinstance(value, str):
        match = _PORT.match(value.strip())
        if match:
            parts = [
                (match.group(1) or "+") + match.group(2).lower(),
                (match.group(3) or "+") + match.group(4).lower(),
            ]
    elif (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(v, str) for v in value)
    ):
        axes = [_AXIS.match(v) for v in value]
        matched = [m for m in axes if m is not None]
        if len(matched) == 2:
            parts = [(m.group(1) or "+") + m.group(2).lower() for m in matched]
    if parts is None:
        raise InvalidValueError(f"{prefix}port vector {value!r} is malformed; expected {PORT_HELP}")
    if parts[0][1] == parts[1][1]:
        raise InvalidValueError(
            f"{prefix}port vector {value!r} is not perpendicular: a = {parts[0]} and "
            f"b = {parts[1]} lie on one axis; expected {PORT_HELP}"
        )
    return Port(parts[0], parts[1])


# -- the assembly ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Assembly:
    """An AIM: module names and types (rows; row 0 is the base), joint names and connector types
    (columns), and the port vectors ``ports[row][column]`` (None where the AIM has 0).

    Construction validates the structure and derives the tree rooted at the base: ``parents[i]`` is
    the parent row of module i and ``parent_joints[i]`` the column joining them (-1 for the base);
    ``order`` lists the rows breadth first from the base; ``leaves`` the rows without children
    (the base only if it is the only module). ``module_serials`` / ``joint_serials``: the serial
    number of the physical module or connector instance at each row / column (None where not
    given; empty: none given); a serial appears at most once in an assembly.
    """

    name: str
    modules: tuple[str, ...]
    module_types: tuple[str, ...]
    joints: tuple[str, ...]
    joint_types: tuple[str, ...]
    ports: tuple[tuple[Port | None, ...], ...]
    module_serials: tuple[str | None, ...] = ()
    joint_serials: tuple[str | None, ...] = ()
    parents: tuple[int, ...] = field(init=False, compare=False, repr=False)
    parent_joints: tuple[int, ...] = field(init=False, compare=False, repr=False)
    order: tuple[int, ...] = field(init=False, compare=False, repr=False)
    leaves: tuple[int, ...] = field(init=False, compare=False, repr=False)

    def __post_init__(self):
        set_ = object.__setattr__
        for attr in ("modules", "module_types", "joints", "joint_types"):
            set_(self, attr, tuple(getattr(self, attr)))
        set_(self, "ports", tuple(tuple(row) for row in self.ports))
        self._check_names()
        self._check_serials()
        self._check_matrix()
        parents, parent_joints, order = self._tree()
        set_(self, "parents", parents)
        set_(self, "parent_joints", parent_joints)
        set_(self, "order", order)
        has_child = {p for p in parents if p >= 0}
        leaves = tuple(
            i
            for i in range(len(self.modules))
            if i not in has_child and (i > 0 or len(self.modules) == 1)
        )
        set_(self, "leaves", leaves)
        self._check_generated_names()

    def port(self, row: int, column: int) -> Port:
        """The port vector of module ``row`` at connector ``column`` (an AIM entry, not 0)."""
        port = self.ports[row][column]
        if port is None:
            raise InvalidValueError(
                f"{self.row_label(row)} has no port at {self.column_label(column)}"
            )
        return port

    # -- labels for messages ---------------------------------------------------------------------
    def row_label(self, i: int) -> str:
        return f"row {i} ({self.modules[i]}, {self.module_types[i]})"

    def column_label(self, j: int) -> str:
        return f"column {j + 1} ({self.joints[j]}, {self.joint_types[j]})"

    # -- structure -------------------------------------------------------------------------------
    def ends(self, j: int) -> tuple[int, int]:
        """The two rows a column connects, (parent, child) in the tree rooted at the base."""
        child = self.parent_joints.index(j)
        return self.parents[child], child

    # -- validation ------------------------------------------------------------------------------
    def _check_names(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise InvalidValueError(f"robot name {self.name!r}; it must be a non-empty string")
        if not self.modules:
            raise InvalidValueError("the AIM has no module; row 0 (the base) at least is needed")
        for what, names, types in (
            ("module", self.modules, self.module_types),
            ("joint", self.joints, self.joint_types),
        ):
            if len(names) != len(types):
                raise InvalidValueError(f"{len(names)} {what} names but {len(types)} {what} types")
            for k, (n, t) in enumerate(zip(names, types)):
                if not isinstance(n, str) or not NAME_PATTERN.match(n) or n == "universe":
                    place = f"row {k}" if what == "module" else f"column {k + 1}"
                    raise InvalidValueError(
                        f"{what} name {n!r} ({place}); names are letters, "
                        "digits, '_' and '-', start with a letter or '_' (and are not 'universe')"
                    )
                if not isinstance(t, str) or not t.strip():
                    raise InvalidValueError(
                        f"{what} {n!r} has the type {t!r}; a type is a catalog name such as "
                        f"{'Lr1' if what == 'module' else 'Jr1'}"
                    )
        seen: dict[str, str] = {}
        for what, names in (("module", self.modules), ("joint", self.joints)):
            for n in names:
                if n in seen:
                    raise InvalidValueError(
                        f"the name {n!r} is used by a {seen[n]} and a {what}; module and "
                        "joint names must all differ"
                    )
                seen[n] = what

    def _check_serials(self) -> None:
        set_ = object.__setattr__
        seen: dict[str, str] = {}
        for attr, names, what in (
            ("module_serials", self.modules, "module"),
            ("joint_serials", self.joints, "joint"),
        ):
            serials = tuple(getattr(self, attr)) or (None,) * len(names)
            if len(serials) != len(names):
                raise InvalidValueError(
                    f"{len(serials)} {what} serials for {len(names)} {what}s; give one per "
                    f"{what} (null where unknown)"
                )
            for name, serial in zip(names, serials):
                if serial is None:
                    continue
                if not isinstance(serial, str) or not SERIAL_PATTERN.match(serial):
                    raise InvalidValueError(
                        f"{what} {name!r} has the serial {serial!r}; a serial is letters, digits, "
                        "'-', '_' and '.', starting with a letter or digit"
                    )
                if serial in seen:
                    raise InvalidValueError(
                        f"serial {serial!r} is used twice in one assembly ({seen[serial]} and "
                        f"{what} {name!r}); one physical instance sits in one place"
                    )
                seen[serial] = f"{what} {name!r}"
            set_(self, attr, serials)

    def _check_matrix(self) -> None:
        n, m = len(self.modules), len(self.joints)
        if len(self.ports) != n:
            raise InvalidValueError(
                f"the AIM has {len(self.ports)} rows for {n} modules; one row per module"
            )
        for i, row in enumerate(self.ports):
            if len(row) != m:
                raise InvalidValueError(
                    f"{self.row_label(i)} has {counted(len(row), 'entry')}; every row "
                    f"needs {m}, one per joint (the matrix is ragged)"
                )
            for j, port in enumerate(row):
                if port is not None and not isinstance(port, Port):
                    raise InvalidValueError(
                        f"{self.row_label(i)}, {self.column_label(j)}: entry {port!r} is not a "
                        "Port (use parse_port)"
                    )
        for j in range(m):
            rows = [i for i in range(n) if self.ports[i][j] is not None]
            if len(rows) != 2:
                found = ", ".join(self.modules[i] for i in rows) or "none"
                raise InvalidValueError(
                    f"{self.column_label(j)} has {counted(len(rows), 'entry')} (modules: "
                    f"{found}); a joint connects exactly two modules, so each column has exactly "
                    "two port vectors"
                )
        for i, row in enumerate(self.ports):
            used: dict[str, int] = {}
            for j, port in enumerate(row):
                if port is None:
                    continue
                if port.socket in used:
                    raise InvalidValueError(
                        f"{self.row_label(i)}: socket {port.socket} is used by "
                        f"{self.column_label(used[port.socket])} "
                        f"and {self.column_label(j)}; each socket takes one connector"
                    )
                used[port.socket] = j

    def _tree(self):
        n, m = len(self.modules), len(self.joints)
        ends = [tuple(i for i in range(n) if self.ports[i][j] is not None) for j in range(m)]
        adjacency: dict[int, list[tuple[int, int]]] = {i: [] for i in range(n)}
        component = list(range(n))

        def find(i):
            while component[i] != i:
                component[i] = component[component[i]]
                i = component[i]
            return i

        for j, (u, v) in enumerate(ends):
            if find(u) == find(v):
                path = self._path(adjacency, u, v)
                cycle = " - ".join(self.modules[i] for i in path + [u])
                raise InvalidValueError(
                    f"{self.column_label(j)} closes a loop {cycle}; closed kinematic chains are "
                    "not supported, the AIM must be a tree rooted at the base (row 0)"
                )
            component[find(u)] = find(v)
            adjacency[u].append((v, j))
            adjacency[v].append((u, j))
        parents, parent_joints, order = [-1] * n, [-1] * n, [0]
        queue, seen = deque([0]), {0}
        while queue:
            u = queue.popleft()
            for v, j in sorted(adjacency[u], key=lambda e: e[1]):
                if v not in seen:
                    seen.add(v)
                    parents[v], parent_joints[v] = u, j
                    order.append(v)
                    queue.append(v)
        missing = [i for i in range(n) if i not in seen]
        if missing:
            labels = "; ".join(self.row_label(i) for i in missing)
            raise InvalidValueError(
                f"{labels}: not connected to the base {self.modules[0]} (row 0); every module "
                "must be reached from the base through the joints"
            )
        return tuple(parents), tuple(parent_joints), tuple(order)

    @staticmethod
    def _path(adjacency, start: int, goal: int) -> list[int]:
        previous: dict[int, int | None] = {start: None}
        queue = deque([start])
        while queue:
            u = queue.popleft()
            for v, _ in adjacency[u]:
                if v not in previous:
                    previous[v] = u
                    queue.append(v)
        path: list[int] = []
        node: int | None = goal
        while node is not None:
            path.append(node)
            node = previous[node]
        return path[::-1]

    def _check_generated_names(self) -> None:
        taken = set(self.modules) | set(self.joints)
        for i in self.leaves:
            for generated in (EE_LINK.format(self.modules[i]), EE_JOINT.format(self.modules[i])):
                if generated in taken:
                    raise InvalidValueError(
                        f"the end-effector of leaf module {self.modules[i]!r} would be named "
                        f"{generated!r}, which is already a module or joint name; rename it"
                    )
                taken.add(generated)
