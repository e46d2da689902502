"""A Timor assembly: module instances of one set and the connections between their connectors.

Constructing a :class:`TimorAssembly` checks it against its set: every connection names two
instances and a connector of each, no connector is used twice (the base's included), the mating
connectors match (female with male or hermaphroditic with hermaphroditic, equal types and sizes;
every mismatch of the assembly named in one message), and the connections form a tree reaching
every instance from the base. Files are read by :mod:`modcal_pin.assembly.timor_files`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..exceptions import InvalidValueError, UnknownNameError
from .timor_set import Connector, Module, ModuleSet

Connection = tuple[int, str, int, str]


def timor_instance_names(module_ids: tuple[str, ...]) -> tuple[str, ...]:
    """Timor's names of the instances of ``moduleOrder``: a module's first instance is named by
    its ID, later ones ``ID-1``, ``ID-2``, ... (the first suffix not yet taken)."""
    names: list[str] = []
    for module_id in module_ids:
        name, k = module_id, 0
        while name in names:
            k += 1
            name = f"{module_id}-{k}"
        names.append(name)
    return tuple(names)


@dataclass(frozen=True, eq=False)
class TimorAssembly:
    """Instances ``modules`` of ``module_set`` named ``instances`` (frame and joint names start
    with them), ``connections`` (instance, connector, instance, connector), the ``base``
    (instance, connector) and ``base_pose`` (4, 4) [m]: the world placement of the base, as
    Timor's ``basePose`` (the base connector sits at ``base_pose @ Rx(pi)``); ``serials``: the
    physical instance of each module (None where not given; empty: none given), for a kit."""

    name: str
    module_set: ModuleSet = field(repr=False)
    instances: tuple[str, ...]
    modules: tuple[Module, ...] = field(repr=False)
    connections: tuple[Connection, ...]
    base: tuple[int, str]
    base_pose: np.ndarray = field(default_factory=lambda: np.eye(4), repr=False)
    serials: tuple[str | None, ...] = ()

    def __post_init__(self) -> None:
        if len(self.instances) != len(self.modules) or not self.modules:
            raise InvalidValueError(
                f"{len(self.instances)} instance names for {len(self.modules)} modules; the "
                "assembly needs one name per module instance and one instance at least"
            )
        if len(set(self.instances)) != len(self.instances):
            raise InvalidValueError(f"instance names {list(self.instances)} repeat a name")
        self._check_serials()
        used = {self._end(*self.base, "the base connection"): "the base connection"}
        mismatches = []
        for k, (a, con_a, b, con_b) in enumerate(self.connections):
            where = f"connection {k} {[a, con_a, b, con_b]}"
            if a == b:
                raise InvalidValueError(f"{where} joins module {a} to itself")
            ends = (self._end(a, con_a, where), self._end(b, con_b, where))
            for end in ends:
                if end in used:
                    raise InvalidValueError(
                        f"{where}: connector {end[1]!r} of {self.label(end[0])} is used twice "
                        f"(also by {used[end]}); a connector takes one connection"
                    )
                used[end] = where
            found = self.connector(a, con_a).mismatches(self.connector(b, con_b))
            if found:
                mismatches.append(
                    f"{where}: {self.label(a)} connector {con_a!r} cannot mate "
                    f"{self.label(b)} connector {con_b!r} ({', '.join(found)})"
                )
        if mismatches:
            raise InvalidValueError(
                f"{len(mismatches)} incompatible connection(s): " + "; ".join(mismatches)
            )
        self._check_tree()

    def _check_serials(self) -> None:
        if self.serials and len(self.serials) != len(self.modules):
            raise InvalidValueError(
                f"{len(self.serials)} serials for {len(self.modules)} modules; give one per "
                "module instance (None where unknown)"
            )
        seen: dict[str, int] = {}
        for k, serial in enumerate(self.serials):
            if serial is None:
                continue
            if serial in seen:
                raise InvalidValueError(
                    f"serial {serial!r} is given to {self.label(seen[serial])} and to "
                    f"{self.label(k)}; a serial names one physical instance"
                )
            seen[serial] = k

    def label(self, index: int) -> str:
        """``module 2 (21)``: an instance for messages, by index and name."""
        return f"module {index} ({self.instances[index]})"

    def connector(self, index: int, connector_id: str) -> Connector:
        """Connector ``connector_id`` of instance ``index`` (which the checks found)."""
        found = self.modules[index].connector(connector_id)
        if found is None:
            raise UnknownNameError(f"{self.label(index)} has no connector {connector_id!r}")
        return found[1]

    def free_connectors(self) -> tuple[tuple[int, str], ...]:
        """(instance, connector) of every connector neither connected nor the base."""
        taken = {self.base} | {(a, c) for a, c, _, _ in self.connections}
        taken |= {(b, c) for _, _, b, c in self.connections}
        return tuple(
            (i, c)
            for i, m in enumerate(self.modules)
            for c in m.connector_ids
            if (i, c) not in taken
        )

    def _end(self, index: object, connector_id: object, where: str) -> tuple[int, str]:
        if isinstance(index, bool) or not isinstance(index, int):
            raise InvalidValueError(f"{where}: module index {index!r} is not an integer")
        if not 0 <= index < len(self.modules):
            raise InvalidValueError(
                f"{where}: module index {index}; the assembly has modules 0 to "
                f"{len(self.modules) - 1}"
            )
        module = self.modules[index]
        if module.connector(str(connector_id)) is None:
            raise UnknownNameError(
                f"{where}: {self.label(index)} has no connector {connector_id!r}; its "
                f"connectors: {', '.join(module.connector_ids) or 'none'}"
            )
        return index, str(connector_id)

    def _check_tree(self) -> None:
        root = list(range(len(self.modules)))

        def find(i: int) -> int:
            while root[i] != i:
                root[i] = root[root[i]]
                i = root[i]
            return i

        for k, (a, _, b, _) in enumerate(self.connections):
            if find(a) == find(b):
                raise InvalidValueError(
                    f"connection {k} closes a loop between {self.label(a)} and {self.label(b)}; "
                    "closed chains are not supported, the assembly must be a tree"
                )
            root[find(a)] = find(b)
        base = find(self.base[0])
        loose = [self.label(i) for i in range(len(self.modules)) if find(i) != base]
        if loose:
            raise InvalidValueError(
                f"{', '.join(loose)}: not connected to the base {self.label(self.base[0])}; "
                "every module must be reached from the base through the connections"
            )


def base_connector(
    modules: tuple[Module, ...], connections: tuple[Connection, ...]
) -> tuple[int, str]:
    """Timor's base when ``baseConnection`` is not given: the one connector of type ``base``
    that no connection uses."""
    used = {(a, c) for a, c, _, _ in connections} | {(b, c) for _, _, b, c in connections}
    found = [
        (i, c.id)
        for i, m in enumerate(modules)
        for body in m.bodies
        for c in body.connectors
        if c.type == "base" and (i, c.id) not in used
    ]
    if len(found) != 1:
        raise InvalidValueError(
            f"no baseConnection is given and {len(found)} free connectors of type 'base' were "
            f"found ({found}); give baseConnection: [[module index, connector, 0]]"
        )
    return found[0]


def serial_connections(
    modules: tuple[Module, ...],
) -> tuple[tuple[Connection, ...], tuple[int, str]]:
    """Timor's fallback without ``moduleConnection``: a chain in ``moduleOrder``, each module
    fastened by the one way its connectors mate a free connector of the module before it.
    Returns the connections and the base (module 0's one ``base`` connector)."""
    bases = [c.id for b in modules[0].bodies for c in b.connectors if c.type == "base"]
    if len(bases) != 1:
        raise InvalidValueError(
            f"without moduleConnection the first module ({modules[0].id}) needs exactly one "
            f"connector of type 'base'; it has {len(bases)}"
        )
    used = {(0, bases[0])}
    connections: list[Connection] = []
    for i in range(1, len(modules)):
        free = [(k, c) for k in range(i) for b in modules[k].bodies for c in b.connectors]
        free = [(k, c) for k, c in free if (k, c.id) not in used]
        ways = [
            (k, c.id, i, own.id)
            for own in (c for b in modules[i].bodies for c in b.connectors)
            for k, c in free
            if not own.mismatches(c)
        ]
        if len(ways) != 1 or ways[0][0] != i - 1:
            raise InvalidValueError(
                f"without moduleConnection, module {i} ({modules[i].id}) must mate the module "
                f"before it in exactly one way; found {len(ways)}: {ways}; give moduleConnection"
            )
        connections.append(ways[0])
        used |= {(ways[0][0], ways[0][1]), (i, ways[0][3])}
    return tuple(connections), (0, bases[0])
