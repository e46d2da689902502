"""The kit calibration: the manufacturing errors of physical module and connector instances.

A kit maps serial numbers to instances. A module instance has one error twist per socket face,
``[dx, dy, dz, rx, ry, rz]`` (m, rad) right-multiplied on that socket's nominal frame, and a
``joint_offset`` (rad or m) when it has an actuated socket. A connector instance has one error
twist, right-multiplied on the connector frame. Missing entries are zero. The frames are defined
in :mod:`modcal_pin.kit.chain` and docs/kit.md. A calibrated kit also carries standard deviations,
an ``identified`` flag per component, its free directions and its covariance.

File (YAML)::

    kit_calibration: 1
    modules:
      R-001: {type: Lr1, sockets: {"+z": [0, 0, 0, 0, 0, 0]}, joint_offset: 0.0}
    connectors:
      J-001: {type: Jr1, error: [0, 0, 0, 0, 0, 0]}
    timor_modules:                 # Timor module instances (:mod:`modcal_pin.kit.timor_entries`)
      A-21: {module: "21", connectors: {...}, joints: {...}, joint_offsets: {...}}
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from ..assembly.catalog import check_keys
from ..exceptions import InvalidValueError, ModcalError
from ..yaml_files import load_yaml, yaml_problem
from .timor_entries import TimorInstance, read_timor_entries, timor_entries

TWIST = ("dx", "dy", "dz", "rx", "ry", "rz")
FACES = ("+x", "-x", "+y", "-y", "+z", "-z")
_TOP_KEYS = {
    "kit_calibration",
    "modules",
    "connectors",
    "free_directions",
    "covariance",
    "description",
    "timor_modules",
}
_MODULE_KEYS = {"type", "sockets", "joint_offset", "std", "identified"}
_CONNECTOR_KEYS = {"type", "error", "std", "identified"}


@dataclass(frozen=True)
class Kit:
    """Instance errors by serial: ``modules`` {serial: (type, {face: twist (6,)}, joint_offset)},
    ``connectors`` {serial: (type, twist (6,))}; values in m and rad. ``std`` and ``identified``
    {parameter name: value} come with a calibrated kit, as do ``free_directions`` (each a
    {parameter name: coefficient} unit vector the data could not see) and ``covariance``
    (parameter names, matrix)."""

    modules: Mapping[str, tuple[str, Mapping[str, np.ndarray], float]] = field(default_factory=dict)
    connectors: Mapping[str, tuple[str, np.ndarray]] = field(default_factory=dict)
    std: Mapping[str, float] = field(default_factory=dict)
    identified: Mapping[str, bool] = field(default_factory=dict)
    free_directions: tuple[Mapping[str, float], ...] = ()
    covariance: tuple[tuple[str, ...], np.ndarray] | None = None
    timor: Mapping[str, TimorInstance] = field(default_factory=dict)

    def socket_error(self, serial: str | None, face: str) -> np.ndarray:
        entry = self.modules.get(serial) if serial else None
        return np.array(entry[1].get(face, np.zeros(6)), dtype=float) if entry else np.zeros(6)

    def joint_offset(self, serial: str | None) -> float:
        entry = self.modules.get(serial) if serial else None
        return float(entry[2]) if entry else 0.0

    def connector_error(self, serial: str | None) -> np.ndarray:
        entry = self.connectors.get(serial) if serial else None
        return np.array(entry[1], dtype=float) if entry else np.zeros(6)

    def timor_twist(self, key: tuple) -> np.ndarray:
        """A Timor instance's error twist (6,) of ``("timor_connector" | "timor_joint", serial,
        element)`` (:mod:`modcal_pin.kit.timor_entries`); zero when the kit has none."""
        kind, serial, element = key
        entry = self.timor.get(serial)
        table = (entry.connectors if kind == "timor_connector" else entry.joints) if entry else {}
        return np.array(table.get(element, np.zeros(6)), dtype=float)

    def timor_offset(self, key: tuple | None) -> float:
        """A Timor instance's joint offset of ``("timor_offset", serial, joint)`` [rad or m]."""
        entry = self.timor.get(key[1]) if key else None
        return float(entry.offsets.get(key[2], 0.0)) if entry and key else 0.0

    def type_of(self, serial: str) -> str | None:
        if serial in self.timor:
            return self.timor[serial].module
        if serial in self.modules:
            return self.modules[serial][0]
        if serial in self.connectors:
            return self.connectors[serial][0]
        return None


def read_kit(path: str | Path) -> Kit:
    """A kit from its YAML file; errors name the file, the serial and the entry."""
    try:
        with open(path, encoding="utf-8") as handle:
            head, matrix = _split_matrix(handle.read())
        data = load_yaml(head)
        if (
            matrix is not None
            and isinstance(data, dict)
            and isinstance(data.get("covariance"), dict)
        ):
            data["covariance"]["matrix"] = matrix
    except OSError as err:
        raise ModcalError(f"cannot read kit file {str(path)!r}: {err.strerror or err}") from None
    except yaml.YAMLError as err:
        raise InvalidValueError(
            f"kit file {str(path)!r} is not valid YAML: {yaml_problem(err)}"
        ) from None
    try:
        return kit_from_mapping(data)
    except ModcalError as err:
        raise type(err)(f"{path}: {err}") from None


_MATRIX_MARK = "\n  matrix:\n"
_YAML_SPECIAL = {".inf": np.inf, "-.inf": -np.inf, ".nan": np.nan}


def _split_matrix(text: str) -> tuple[str, np.ndarray | None]:
    """The kit text without a covariance matrix in the form :func:`kit_yaml` writes it (one
    ``  - [a, b, ...]`` row per line, at the end), and that matrix read by numpy; the text as it
    is otherwise (YAML's own parser takes seconds for a few hundred parameters)."""
    at = text.rfind(_MATRIX_MARK)
    if at < 0:
        return text, None
    rows = []
    for line in text[at + len(_MATRIX_MARK) :].splitlines():
        if not (line.startswith("  - [") and line.endswith("]")):
            return text, None
        try:
            rows.append(
                [_YAML_SPECIAL.get(v.strip(), None) or float(v) for v in line[5:-1].split(",")]
            )
        except ValueError:
            return text, None
    if not rows or len({len(r) for r in rows}) != 1:
        return text, None
    return text[: at + 1], np.array(rows, dtype=float)


def kit_from_mapping(data: object) -> Kit:
    if not isinstance(data, Mapping) or data.get("kit_calibration") != 1:
        raise InvalidValueError(
            "a kit file is a mapping starting with 'kit_calibration: 1' (the format version), "
            "then 'modules' and 'connectors'"
        )
    check_keys(data, _TOP_KEYS, "kit")
    std: dict[str, float] = {}
    identified: dict[str, bool] = {}
    modules = {}
    for serial, entry in _entries(data, "modules"):
        check_keys(entry, _MODULE_KEYS, f"module {serial}")
        sockets_raw = entry.get("sockets") or {}
        if not isinstance(sockets_raw, Mapping):
            raise InvalidValueError(
                f"module {serial}: 'sockets' must map faces ('+z', ...) to twists"
            )
        sockets = {}
        for face, value in sockets_raw.items():
            if face not in FACES:
                raise InvalidValueError(
                    f"module {serial}: socket face {face!r}; allowed: {list(FACES)} (quote them)"
                )
            sockets[face] = _twist(value, f"module {serial}, socket {face}")
        offset = _number(entry.get("joint_offset", 0.0), f"module {serial}: joint_offset")
        modules[serial] = (_type(entry, serial), sockets, offset)
        _uncertainty(entry, serial, std, identified, sockets)
    connectors = {}
    for serial, entry in _entries(data, "connectors"):
        check_keys(entry, _CONNECTOR_KEYS, f"connector {serial}")
        connectors[serial] = (
            _type(entry, serial),
            _twist(entry.get("error", [0.0] * 6), f"connector {serial}"),
        )
        _uncertainty(entry, serial, std, identified, None)
    timor = read_timor_entries(data.get("timor_modules"), _twist, _number, (std, identified))
    clash = sorted(set(modules) & set(connectors))
    if clash:
        raise InvalidValueError(
            f"serial(s) {clash} are both a module and a connector; a serial names one instance"
        )
    clash = sorted((set(modules) | set(connectors)) & set(timor))
    if clash:
        raise InvalidValueError(
            f"serial(s) {clash} are both a Timor module and a cube module or connector; a serial "
            "names one instance"
        )
    free = tuple(
        {str(k): float(v) for k, v in d.items()} for d in data.get("free_directions") or ()
    )
    covariance = None
    if data.get("covariance"):
        cov = data["covariance"]
        covariance = (tuple(cov["parameters"]), np.array(cov["matrix"], dtype=float))
    return Kit(modules, connectors, std, identified, free, covariance, timor)


def _entries(data: Mapping, key: str):
    section = data.get(key) or {}
    if not isinstance(section, Mapping):
        raise InvalidValueError(f"kit '{key}' must map serial numbers to entries")
    for serial, entry in section.items():
        if not isinstance(entry, Mapping):
            raise InvalidValueError(
                f"kit {key[:-1]} {serial!r}: expected a mapping with 'type' and the errors"
            )
        yield str(serial), entry


def _type(entry: Mapping, serial: str) -> str:
    kind = entry.get("type")
    if not isinstance(kind, str) or not kind.strip():
        raise InvalidValueError(
            f"kit entry {serial}: 'type' {kind!r}; give the catalog type, e.g. Lr1 or Jr1"
        )
    return kind.strip()


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise InvalidValueError(f"{where} = {value!r}; it must be a finite number")
    return float(value)


def _twist(value, where: str) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != 6:
        raise InvalidValueError(
            f"{where}: {value!r}; give six numbers [dx, dy, dz, rx, ry, rz] (m, rad)"
        )
    return np.array([_number(v, where) for v in value])


def _uncertainty(entry: Mapping, serial: str, std: dict, identified: dict, sockets) -> None:
    """Read a calibrated entry's ``std`` and ``identified`` into flat {parameter name: value}
    maps."""
    for key, out, cast in (("std", std, float), ("identified", identified, bool)):
        value = entry.get(key)
        if value is None:
            continue
        if sockets is None:
            for c, v in zip(TWIST, value):
                out[f"{serial}.{c}"] = cast(v)
            continue
        for face, twist in (value.get("sockets") or {}).items():
            for c, v in zip(TWIST, twist):
                out[f"{serial}.{face}.{c}"] = cast(v)
        if "joint_offset" in value:
            out[f"{serial}.joint_offset"] = cast(value["joint_offset"])


def kit_yaml(kit: Kit, description: str = "") -> str:
    """The kit file text (floats exactly, via repr)."""
    out: dict = {"kit_calibration": 1}
    if description:
        out["description"] = description
    out["modules"] = {}
    for serial, (kind, sockets, offset) in kit.modules.items():
        entry: dict = {
            "type": kind,
            "sockets": {f: [float(v) for v in t] for f, t in sockets.items()},
            "joint_offset": float(offset),
        }
        for key, flat in (("std", kit.std), ("identified", kit.identified)):
            faces = {
                f: [flat[f"{serial}.{f}.{c}"] for c in TWIST]
                for f in sockets
                if f"{serial}.{f}.dx" in flat
            }
            extra: dict = {"sockets": faces} if faces else {}
            if f"{serial}.joint_offset" in flat:
                extra["joint_offset"] = flat[f"{serial}.joint_offset"]
            if extra:
                entry[key] = extra
        out["modules"][serial] = entry
    out["connectors"] = {}
    for serial, (kind, error) in kit.connectors.items():
        entry = {"type": kind, "error": [float(v) for v in error]}
        for key, flat in (("std", kit.std), ("identified", kit.identified)):
            if f"{serial}.dx" in flat:
                entry[key] = [flat[f"{serial}.{c}"] for c in TWIST]
        out["connectors"][serial] = entry
    if kit.timor:
        out["timor_modules"] = timor_entries(kit.timor, kit.std, kit.identified)
    if kit.free_directions:
        out["free_directions"] = [dict(d) for d in kit.free_directions]
    text = yaml.safe_dump(out, sort_keys=False, default_flow_style=None, width=120)
    if kit.covariance is not None:
        text += _covariance_yaml(*kit.covariance)
    return text


def _covariance_yaml(names, matrix: np.ndarray) -> str:
    """The covariance block, its matrix written row by row (YAML's emitter takes seconds for a
    few hundred parameters); floats exactly, in the form YAML reads back as floats."""
    head = yaml.safe_dump(
        {"covariance": {"parameters": list(names)}}, default_flow_style=None, width=120
    )
    rows = ["  matrix:"] + [
        "  - [" + ", ".join(_yaml_float(v) for v in row) + "]" for row in np.asarray(matrix, float)
    ]
    return head + "\n".join(rows) + "\n"


def _yaml_float(value: float) -> str:
    """``repr`` of a float as YAML 1.1 reads it (an exponent needs a fraction: ``1.0e-05``)."""
    text = repr(float(value))
    if not np.isfinite(value):
        return {"inf": ".inf", "-inf": "-.inf"}.get(text, ".nan")
    if "e" in text and "." not in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text
