"""The instance parameters some assemblies use: which sockets, joint offsets and connectors, their
columns and their names (``R-001.+z.dx``, ``R-001.joint_offset``, ``J-001.dx``)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..engine.error_model import ErrorBlock
from ..exceptions import InvalidValueError
from .chain import KitAssembly, parameter_names
from .kit_file import Kit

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
    def of(cls, assemblies: Sequence[KitAssembly], names: Sequence[str] = ()) -> KitLayout:
        """The parameters the ``assemblies`` use, then those of the parameter ``names`` (of a
        starting kit's calibration) that they do not."""
        keys: list = []
        for ka in assemblies:
            for d in ka.dyads:
                keys += [("socket", *d.parent_socket), ("socket", *d.child_socket)]
                if d.driver is not None:
                    keys.append(("offset", d.driver_serial))
                keys.append(("connector", d.connector))
        keys = list(dict.fromkeys(keys + [parameter_key(name) for name in names]))
        columns, names, c = {}, [], 0
        for key in keys:
            columns[key] = c
            names += parameter_names(key)
            c += 1 if key[0] == "offset" else 6
        return cls(tuple(keys), columns, tuple(names))

    @property
    def size(self) -> int:
        return len(self.names)

    def error_blocks(self, prismatic: set[str]) -> tuple[ErrorBlock, ...]:
        """The solver's blocks of these parameters, in this layout's order and columns: a twist
        per socket and connector, an offset block per joint offset (``prismatic``: the serials
        whose joint slides)."""
        blocks = []
        for key in self.keys:
            if key[0] == "socket":
                blocks.append(ErrorBlock("socket", f"{key[1]}.{key[2]}"))
            elif key[0] == "offset":
                blocks.append(
                    ErrorBlock("offset", key[1], offset=True, prismatic=key[1] in prismatic)
                )
            else:
                blocks.append(ErrorBlock("connector", key[1]))
        return tuple(blocks)

    def values(self, kit: Kit) -> np.ndarray:
        x = np.zeros(self.size)
        for key, c in self.columns.items():
            if key[0] == "socket":
                x[c : c + 6] = kit.socket_error(key[1], key[2])
            elif key[0] == "offset":
                x[c] = kit.joint_offset(key[1])
            else:
                x[c : c + 6] = kit.connector_error(key[1])
        return x


def parameter_key(name: str) -> tuple:
    """The parameter key of a component name (``R-001.+z.dx``, ``R-001.joint_offset``, ``J-001.dx``)."""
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
