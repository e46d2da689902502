"""A kit's Timor module instances: their errors, parameter names and the kit file's entries.

A Timor module instance (by serial) has an error twist per connector, right-multiplied on the
connector's pose in its body, an error twist per joint, right-multiplied on the joint's
``poseParent``, and a joint offset per moving joint, added to the joint's value in the module's
own sense (from the joint's parent body to its child). Parameters are named
``SERIAL:connector:ID.dx``, ``SERIAL:joint:ID.dx`` and ``SERIAL:joint:ID.joint_offset``.

File entries (under ``timor_modules``)::

    J-001:
      module: "21"
      connectors: {21_proximal_connector: [0, 0, 0, 0, 0, 0]}
      joints: {21_joint_1: [0, 0, 0, 0, 0, 0]}
      joint_offsets: {21_joint_1: 0.0}
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import InvalidValueError

TWIST = ("dx", "dy", "dz", "rx", "ry", "rz")
KINDS = {"timor_connector": "connector", "timor_joint": "joint", "timor_offset": "joint"}
_SECTIONS = {
    "timor_connector": "connectors",
    "timor_joint": "joints",
    "timor_offset": "joint_offsets",
}
_KEYS = {"module", "connectors", "joints", "joint_offsets", "std", "identified"}


@dataclass(frozen=True)
class TimorInstance:
    """A Timor module instance's errors: ``module`` its module ID in the set; ``connectors``
    {connector ID: twist (6,)} right-multiplied on the connector's pose; ``joints`` {joint ID:
    twist (6,)} right-multiplied on the joint's ``poseParent``; ``offsets`` {joint ID: offset}
    [rad or m] added to the joint's value in the module's own sense (parent body to child)."""

    module: str
    connectors: Mapping[str, np.ndarray] = field(default_factory=dict)
    joints: Mapping[str, np.ndarray] = field(default_factory=dict)
    offsets: Mapping[str, float] = field(default_factory=dict)


def is_timor_key(key: tuple) -> bool:
    return key[0] in KINDS


def timor_names(key: tuple) -> list[str]:
    """The component names of a Timor instance parameter ``(kind, serial, element)``."""
    prefix = f"{key[1]}:{KINDS[key[0]]}:{key[2]}"
    return (
        [f"{prefix}.joint_offset"] if key[0] == "timor_offset" else [f"{prefix}.{c}" for c in TWIST]
    )


def timor_key(name: str) -> tuple | None:
    """The parameter key of a Timor component name, or None if ``name`` is not one."""
    serial, _, rest = name.partition(":")
    kind, _, element = rest.partition(":")
    if kind not in ("connector", "joint") or "." not in element:
        return None
    element, component = element.rsplit(".", 1)
    if component == "joint_offset" and kind == "joint":
        return ("timor_offset", serial, element)
    if component not in TWIST:
        return None
    return ("timor_connector" if kind == "connector" else "timor_joint", serial, element)


def read_timor_entries(
    section: object,
    twist: Callable[[object, str], np.ndarray],
    number: Callable[[object, str], float],
    flat: tuple[dict, dict],
) -> dict[str, TimorInstance]:
    """The ``timor_modules`` section of a kit file; ``flat`` (std, identified) receive the
    calibration record by parameter name."""
    if section is None:
        return {}
    if not isinstance(section, Mapping):
        raise InvalidValueError("kit 'timor_modules' must map serial numbers to entries")
    out = {}
    for serial, entry in section.items():
        where = f"Timor module {serial}"
        if not isinstance(entry, Mapping) or set(entry) - _KEYS or "module" not in entry:
            raise InvalidValueError(
                f"{where}: expected a mapping with 'module' and some of "
                f"{sorted(_KEYS - {'module'})}"
            )
        tables = {key: _table(entry, key, where) for key in _SECTIONS.values()}
        _record(entry, str(serial), flat)
        out[str(serial)] = TimorInstance(
            str(entry["module"]),
            {k: twist(v, f"{where}, connector {k}") for k, v in tables["connectors"].items()},
            {k: twist(v, f"{where}, joint {k}") for k, v in tables["joints"].items()},
            {
                k: number(v, f"{where}, joint_offset {k}")
                for k, v in tables["joint_offsets"].items()
            },
        )
    return out


def _table(entry: Mapping, key: str, where: str) -> dict[str, object]:
    raw = entry.get(key) or {}
    if not isinstance(raw, Mapping):
        raise InvalidValueError(f"{where}: '{key}' must map element IDs to values")
    return {str(k): v for k, v in raw.items()}


def _record(entry: Mapping, serial: str, flat: tuple[dict, dict]) -> None:
    for name, out in zip(("std", "identified"), flat):
        for kind, key in _SECTIONS.items():
            for element, values in ((entry.get(name) or {}).get(key) or {}).items():
                values = [values] if kind == "timor_offset" else values
                cast = bool if name == "identified" else float
                for n, v in zip(timor_names((kind, serial, str(element))), values):
                    out[n] = cast(v)


def timor_entries(timor: Mapping[str, TimorInstance], std: Mapping, identified: Mapping) -> dict:
    """The ``timor_modules`` section of a kit file (with the calibration record)."""
    out: dict = {}
    for serial, instance in timor.items():
        values = {
            "timor_connector": instance.connectors,
            "timor_joint": instance.joints,
            "timor_offset": instance.offsets,
        }
        entry: dict = {"module": instance.module}
        for kind, key in _SECTIONS.items():
            entry[key] = {e: _plain(v) for e, v in values[kind].items()}
        for name, flat in (("std", std), ("identified", identified)):
            record: dict = {}
            for kind, key in _SECTIONS.items():
                for element in values[kind]:
                    names = timor_names((kind, serial, element))
                    if names[0] in flat:
                        got = [flat[n] for n in names]
                        record.setdefault(key, {})[element] = got[0] if len(got) == 1 else got
            if record:
                entry[name] = record
        out[serial] = entry
    return out


def _plain(value: object) -> float | list[float]:
    array = np.asarray(value, dtype=float)
    return float(array) if array.ndim == 0 else [float(v) for v in array]
