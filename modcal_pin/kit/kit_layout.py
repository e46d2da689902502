"""The instance parameters some assemblies use: which sockets, joint offsets and connectors (or a
Timor instance's connectors, joint placements and joint offsets), their columns and their names
(``R-001.+z.dx``, ``R-001.joint_offset``, ``J-001.dx``, ``M-001:connector:ID.dx``)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..engine.error_model import ErrorBlock
from ..exceptions import InvalidValueError
from .chain import KitAssembly, parameter_names
from .kit_file import Kit
from .timor_chain import TimorKitAssembly
from .timor_entries import is_timor_key, timor_key, timor_names

_SOCKET_NAME = re.compile(r"^(.+)\.([+-][xyz])\.(?:dx|dy|dz|rx|ry|rz)$")
_CONNECTOR_NAME = re.compile(r"^(.+)\.(?:dx|dy|dz|rx|ry|rz)$")


@dataclass(frozen=True)
class KitLayout:
    """The kit parameters some assemblies use: ``keys`` ("socket", serial, face), ("offset", serial)
    or ("connector", serial) in order, each key's first column, and the component names."""

    keys: tuple
    columns: dict = field(repr=False)
    names: tuple[str, ...] = field(repr=False)

    @classmethod
    def of(
        cls, assemblies: Sequence[KitAssembly | TimorKitAssembly], names: Sequence[str] = ()
    ) -> KitLayout:
        """The parameters the ``assemblies`` use, then those of the parameter ``names`` (of a
        starting kit's calibration) that they do not."""
        keys: list = [key for ka in assemblies for key in ka.parameter_keys()]
        keys = list(dict.fromkeys(keys + [parameter_key(name) for name in names]))
        columns, names, c = {}, [], 0
        for key in keys:
            columns[key] = c
            names += timor_names(key) if is_timor_key(key) else parameter_names(key)
            c += 1 if key[0] in ("offset", "timor_offset") else 6
        return cls(tuple(keys), columns, tuple(names))

    @property
    def size(self) -> int:
        return len(self.names)

    def error_blocks(self, prismatic: set[tuple]) -> tuple[ErrorBlock, ...]:
        """The solver's blocks of these parameters, in this layout's order and columns: a twist
        per socket and connector, an offset block per joint offset (``prismatic``: the offset
        keys of sliding joints)."""
        blocks = []
        for key, c in self.columns.items():
            if is_timor_key(key):
                name = self.names[c].rsplit(".", 1)[0]
                offset = key[0] == "timor_offset"
                kind = "offset" if offset else {"timor_joint": "placement"}.get(key[0], "connector")
                blocks.append(ErrorBlock(kind, name, offset, offset and key in prismatic))
            elif key[0] == "socket":
                blocks.append(ErrorBlock("socket", f"{key[1]}.{key[2]}"))
            elif key[0] == "offset":
                blocks.append(ErrorBlock("offset", key[1], offset=True, prismatic=key in prismatic))
            else:
                blocks.append(ErrorBlock("connector", key[1]))
        return tuple(blocks)

    def values(self, kit: Kit) -> np.ndarray:
        x = np.zeros(self.size)
        for key, c in self.columns.items():
            if key[0] == "timor_offset":
                x[c] = kit.timor_offset(key)
            elif is_timor_key(key):
                x[c : c + 6] = kit.timor_twist(key)
            elif key[0] == "socket":
                x[c : c + 6] = kit.socket_error(key[1], key[2])
            elif key[0] == "offset":
                x[c] = kit.joint_offset(key[1])
            else:
                x[c : c + 6] = kit.connector_error(key[1])
        return x


def parameter_key(name: str) -> tuple:
    """The parameter key of a component name (``R-001.+z.dx``, ``R-001.joint_offset``, ``J-001.dx``,
    or a Timor instance's ``J-001:connector:ID.dx``, ``J-001:joint:ID.joint_offset``)."""
    timor = timor_key(name)
    if timor is not None:
        return timor
    match = _SOCKET_NAME.match(name)
    if match:
        return ("socket", match.group(1), match.group(2))
    if name.endswith(".joint_offset"):
        return ("offset", name[: -len(".joint_offset")])
    match = _CONNECTOR_NAME.match(name)
    if not match:
        raise InvalidValueError(
            f"kit parameter {name!r}; expected SERIAL.FACE.dx (sockets), SERIAL.joint_offset or "
            "SERIAL.dx (connectors), with dx, dy, dz, rx, ry or rz"
        )
    return ("connector", match.group(1))
