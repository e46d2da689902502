"""Timor assemblies from files: Timor's own JSON form and our keyed form naming connectors.

* **Timor's form** (as ``timor-python`` writes an assembly)::

      {"moduleSet": "IMPROV",
       "moduleOrder": ["1", "21", "4", "22", "5", "23", "12"],
       "moduleConnection": [[0, "base_out", 1, "21_proximal_connector"], ...],
       "baseConnection": [[0, "base", 0]],
       "basePose": [[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]]}

  Instances are named as Timor names them (``ID``, then ``ID-1``, ``ID-2`` for repeats). Without
  ``moduleConnection`` the modules form a chain in order (each fastened the one way it mates the
  module before); without ``baseConnection`` the base is the one free connector of type ``base``;
  without ``basePose`` the base sits at the world origin. Other keys of a Timor solution file
  (task, cost, trajectory ...) are left alone.

* **keyed form** (YAML or JSON), instances named by the user::

      name: improv_arm
      moduleSet: IMPROV                      # the set's name (its folder)
      modules: {base: "1", shoulder: "21", upper: "4", elbow: "22"}   # in order; name: module ID
      connections:                          # [instance, connector, instance, connector]
        - [base, base_out, shoulder, 21_proximal_connector]
        - [shoulder, 21_distal_connector, upper, 4_proximal_connector]
      base: [base, base]                     # optional, as baseConnection
      basePose: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]   # optional

* **serials** (for a kit, :mod:`modcal_pin.kit.timor_chain`): ``serials: {module index: serial}``
  beside ``moduleOrder``, or a module entry ``{module: ID, serial: S}`` in ``moduleOrder`` or in
  the keyed form's ``modules``. A serial names one physical instance, so it is given once.

The set is the ``--catalog`` given (a ``modules.json`` or its folder) or, without one, the sample
set of that name shipped in an installed ``timor-python`` wheel (found through
``importlib.metadata``; ``timor`` itself is never imported).
"""

from __future__ import annotations

import importlib.metadata
import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from ..yaml_files import load_yaml, yaml_problem
from .aim import SERIAL_PATTERN
from .template_fields import check_keys
from .timor_assembly import (
    Connection,
    TimorAssembly,
    base_connector,
    serial_connections,
    timor_instance_names,
)
from .timor_geometry import pose
from .timor_set import ModuleSet, load_module_set

log = logging.getLogger(__name__)

TIMOR_DISTRIBUTION = "timor-python"
_KEYED_KEYS = {"name", "description", "moduleSet", "modules", "connections", "base", "basePose"}


def is_timor_assembly(data: object) -> bool:
    """Whether a mapping is a Timor assembly (either form) rather than an AIM."""
    return isinstance(data, Mapping) and ("moduleOrder" in data or "moduleSet" in data)


def read_assembly_file(path: str | os.PathLike) -> dict:
    """The mapping in an assembly file: JSON for ``*.json``, YAML otherwise."""
    file = Path(path)
    if not file.is_file():
        raise ModcalError(f"assembly file {str(path)!r} does not exist")
    try:
        text = file.read_text(encoding="utf-8")
        data = json.loads(text) if file.suffix.lower() == ".json" else load_yaml(text)
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read assembly file {str(file)!r}: {err}") from None
    except json.JSONDecodeError as err:
        raise InvalidValueError(f"assembly file {str(file)!r} is not valid JSON: {err}") from None
    except yaml.YAMLError as err:
        raise InvalidValueError(
            f"assembly file {str(file)!r} is not valid YAML: {yaml_problem(err)}"
        ) from None
    if not isinstance(data, dict):
        raise InvalidValueError(f"assembly file {str(file)!r} must hold a mapping")
    return data


def sample_set(name: str) -> Path:
    """The ``modules.json`` of the sample set ``name`` in the installed timor-python wheel."""
    try:
        files = importlib.metadata.distribution(TIMOR_DISTRIBUTION).files or []
    except importlib.metadata.PackageNotFoundError:
        raise ModcalError(
            f"module set {name!r}: give its modules.json with --catalog (timor-python, whose "
            "sample sets could be used instead, is not installed)"
        ) from None
    sets = {
        f.parts[1]: f
        for f in files
        if len(f.parts) == 3 and f.parts[0] == "timor_sample_robots" and f.name == "modules.json"
    }
    if name not in sets:
        raise UnknownNameError(
            f"module set {name!r} is not among timor-python's sample sets "
            f"({', '.join(sorted(sets))}); give its modules.json with --catalog"
        )
    return Path(str(sets[name].locate()))


def load_timor_assembly(
    source: str | os.PathLike | Mapping, catalog: str | os.PathLike | None = None
) -> TimorAssembly:
    """A :class:`TimorAssembly` from a file or mapping in either form, its set from ``catalog``
    (a ``modules.json`` or its folder) or timor-python's sample sets."""
    data = source if isinstance(source, Mapping) else read_assembly_file(source)
    name = Path(source).stem if not isinstance(source, Mapping) else "assembly"
    name = str(data.get("name", name))
    set_name = data.get("moduleSet")
    if catalog is None and not isinstance(set_name, str):
        raise InvalidValueError(
            f"the assembly names no moduleSet ({set_name!r}); name the set or give --catalog"
        )
    module_set = load_module_set(catalog if catalog is not None else sample_set(str(set_name)))
    if set_name is not None and set_name != module_set.name:
        log.info("assembly set %r read from %s (%s)", set_name, module_set.source, module_set.name)
    if "modules" in data:
        return _keyed(data, name, module_set)
    return _timor_form(data, name, module_set)


def _timor_form(data: Mapping, name: str, module_set: ModuleSet) -> TimorAssembly:
    order = data.get("moduleOrder")
    if not isinstance(order, list) or not order:
        raise InvalidValueError(f"'moduleOrder' must be a non-empty list of module IDs: {order!r}")
    entries = [_entry(e, f"moduleOrder[{k}]") for k, e in enumerate(order)]
    order = [module_id for module_id, _ in entries]
    serials = _serials(data.get("serials"), [serial for _, serial in entries])
    ids = tuple(str(i) for i in order)
    modules = tuple(module_set.module(i, f"moduleOrder[{k}]") for k, i in enumerate(order))
    if "moduleConnection" not in data:
        connections, base = serial_connections(modules)
    else:
        connections = _connections(data["moduleConnection"], "moduleConnection")
        base = _base(data.get("baseConnection"), modules, connections)
    return TimorAssembly(
        name,
        module_set,
        timor_instance_names(ids),
        modules,
        connections,
        base,
        _base_pose(data.get("basePose"), timor=True),
        serials,
    )


def _entry(raw: object, where: str) -> tuple[object, str | None]:
    """(module ID, serial or None) of a module entry: an ID, or {module: ID, serial: S}."""
    if not isinstance(raw, Mapping):
        return raw, None
    if set(raw) - {"module", "serial"} or "module" not in raw:
        raise InvalidValueError(
            f"{where} = {dict(raw)!r}; a module entry is its ID or {{module: ID, serial: S}}"
        )
    serial = raw.get("serial")
    return raw["module"], None if serial is None else _serial(serial, where)


def _serial(value: object, where: str) -> str:
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise InvalidValueError(f"{where}: serial {value!r}; a serial is a string")
    serial = str(value)
    if not SERIAL_PATTERN.match(serial):
        raise InvalidValueError(
            f"{where}: serial {serial!r}; serials are letters, digits, '_', '-' and '.'"
        )
    return serial


def _serials(raw: object, given: list[str | None]) -> tuple[str | None, ...]:
    """The serial of each module: ``serials: {module index: serial}`` and those of the entries."""
    if raw is None:
        return tuple(given) if any(s is not None for s in given) else ()
    if not isinstance(raw, Mapping):
        raise InvalidValueError(f"'serials' = {raw!r}; give {{module index: serial}}")
    out = list(given)
    for key, value in raw.items():
        where = f"serials[{key!r}]"
        try:
            index = int(key)
        except (TypeError, ValueError):
            index = -1
        if not 0 <= index < len(out) or isinstance(key, bool):
            raise InvalidValueError(
                f"{where}: module index {key!r}; the assembly has modules 0 to {len(out) - 1}"
            )
        if out[index] is not None:
            raise InvalidValueError(f"{where}: module {index} already has serial {out[index]!r}")
        out[index] = _serial(value, where)
    return tuple(out)


def _connections(
    raw: object, key: str, index: Mapping[str, int] | None = None
) -> tuple[Connection, ...]:
    if not isinstance(raw, list):
        raise InvalidValueError(f"'{key}' must be a list of [module, connector, module, connector]")
    found = []
    for k, entry in enumerate(raw):
        if not (isinstance(entry, list) and len(entry) == 4):
            raise InvalidValueError(
                f"{key}[{k}] = {entry!r}; a connection is [module, connector, module, connector]"
            )
        a, con_a, b, con_b = entry
        if index is not None:
            a, b = (_instance(index, m, f"{key}[{k}]") for m in (a, b))
        found.append((a, str(con_a), b, str(con_b)))
    return tuple(found)


def _instance(index: Mapping[str, int], name: object, where: str) -> int:
    if str(name) not in index:
        raise UnknownNameError(
            f"{where}: instance {name!r} is not in 'modules'; instances: {', '.join(index)}"
        )
    return index[str(name)]


def _base(raw: object, modules: tuple, connections: tuple[Connection, ...]) -> tuple[int, str]:
    if raw is None or raw == []:
        return base_connector(modules, connections)
    if not (isinstance(raw, list) and len(raw) == 1 and isinstance(raw[0], list) and raw[0]):
        raise InvalidValueError(
            f"'baseConnection' = {raw!r}; give one base: [[module index, connector, 0]]"
        )
    entry = raw[0]
    if len(entry) < 2:
        raise InvalidValueError(f"'baseConnection' = {raw!r}; [[module index, connector, 0]]")
    return entry[0], str(entry[1])


def _base_pose(raw: object, timor: bool) -> np.ndarray:
    if raw is None:
        return pose(None, "basePose")
    if timor and isinstance(raw, list) and len(raw) == 1:
        raw = raw[0]  # Timor writes basePose as a list of one pose
    return pose(raw, "basePose")


def _keyed(data: Mapping, name: str, module_set: ModuleSet) -> TimorAssembly:
    check_keys(data, _KEYED_KEYS, "assembly", "keyed Timor")
    raw = data.get("modules")
    if not isinstance(raw, Mapping) or not raw:
        raise InvalidValueError(
            "'modules' must map instance names to module IDs of the set, in order "
            "({base: '1', shoulder: '21'}); the first is usually the base"
        )
    instances = tuple(str(k) for k in raw)
    for instance in instances:
        if not SERIAL_PATTERN.match(instance):
            raise InvalidValueError(
                f"instance name {instance!r}; names are letters, digits, '_', '-' and '.'"
            )
    entries = [_entry(v, f"module {k!r}") for k, v in raw.items()]
    modules = tuple(module_set.module(v, f"module {k!r}") for k, (v, _) in zip(raw, entries))
    index = {m: i for i, m in enumerate(instances)}
    connections = _connections(data.get("connections", []), "connections", index)
    base_raw = data.get("base")
    if base_raw is None:
        base = base_connector(modules, connections)
    elif isinstance(base_raw, list) and len(base_raw) == 2:
        base = (_instance(index, base_raw[0], "base"), str(base_raw[1]))
    else:
        raise InvalidValueError(f"'base' = {base_raw!r}; give [instance, connector]")
    return TimorAssembly(
        name,
        module_set,
        instances,
        modules,
        connections,
        base,
        _base_pose(data.get("basePose"), False),
        _serials(None, [serial for _, serial in entries]),
    )
