"""AIM files (Assembly Incidence Matrix, Chen & Yang 1997) and the immutable :class:`Assembly`.

Rows of an AIM are link modules (row 0 is the base), columns are joints (connectors), and entry
(i, j) is the port vector ``(a,b)`` of the socket of module i that joint j is fastened to, or 0:
``a`` is the socket's outward face normal and ``b`` the connector orientation, both one of
``x, -x, y, -y, z, -z`` (a ``+`` may be written) and ``a`` perpendicular to ``b``.

Two file forms (YAML or JSON) load to the same :class:`Assembly`:

* **matrix form** (a paper AIM typed in verbatim; docs/math.md, 'The AIM and the port-vector
  rule')::

      name: scara                      # optional (default: the file name)
      links:  [Lr1, Lc1, Lr1, Lc1, Lr1, Lp2, Lc2]   # the AIM's last column; row 0 is the base
      joints: [Jr1, Jv1, Jr1, Jv1, Jr2, Jp3]        # the AIM's last row
      aim:                                          # one row per link, one entry per joint
        - ["(z,-y)", 0, 0, 0, 0, 0]
        - ...

  Quote port vectors inside ``[...]`` (YAML splits flow lists at commas). The paper's augmented
  matrix (link types as the last column, joint types as the last row, corner 0) is accepted as
  ``aim`` alone, and a row-0 link type may carry the paper's ``(base)`` note. Modules are named
  ``v0, v1, ...`` by row and joints ``e1, e2, ...`` by column.

* **keyed form**, named modules and a list of connections::

      name: scara
      modules: {base: Lr1, column: Lc1, ...}         # in row order; the first is the base
      connections:                                  # in column order
        - {name: shoulder, type: Jr1, ports: {base: "(z,-y)", column: "(-x,y)"}}

  A connection's ``name`` defaults to ``e<k>`` (its column number).

**Instances.** A physical module or connector may carry its ``serial`` (for a kit calibration,
docs/kit.md): in the keyed form ``modules: {base: {type: Lr1, serial: R-001}, ...}`` (the short
``base: Lr1`` stays valid) and ``{name: j1, type: Jr1, serial: J-001, ports: {...}}``; in the
matrix form the lists ``link_serials`` and ``joint_serials`` beside ``links`` and ``joints``
(null where unknown). A serial appears at most once in an assembly.

**Names in the generated URDF** (:mod:`modcal_pin.assembly.compiler`), functions of the AIM only, so
measurement files and calibrations survive a rebuild: one link per module, named as the module
(``v0`` .. or the keyed name); one joint per column, named as the column (``e1`` .. or the keyed
name), revolute for ``Jr``, prismatic for ``Jp`` and fixed for the virtual ``Jv`` connectors; and
for every leaf module ``m`` (a module other than the base with no child) an end-effector link
``m_ee`` at the module centre on a fixed joint ``m_ee_joint`` (it can carry a tool calibration
block). Names are letters, digits, ``_`` and ``-``, start with a letter or ``_``, and are unique
across modules, joints and the generated end-effector names.

Structure (shape, port syntax, two entries per column, one connector per socket, a tree reaching
every module from the base) is checked on loading (:class:`~modcal_pin.assembly.aim.Assembly`); what
depends on the module catalog (types, sockets, sizes, actuated sockets) is checked when compiling
(:func:`modcal_pin.assembly.compiler.compile_assembly`).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from pathlib import Path

import yaml

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError, counted
from ..yaml_files import load_yaml, yaml_problem
from .aim import EE_JOINT, EE_LINK, Assembly, Port, parse_port
from .catalog import check_keys

__all__ = ["Assembly", "EE_JOINT", "EE_LINK", "Port", "load_assembly", "parse_port"]

_BASE_NOTE = re.compile(r"\s*\(\s*base\s*\)\s*$", re.IGNORECASE)
_MATRIX_KEYS = {"name", "description", "links", "joints", "aim", "link_serials", "joint_serials"}
_KEYED_KEYS = {"name", "description", "modules", "connections"}
_CONNECTION_KEYS = {"name", "type", "ports", "serial"}
_MODULE_KEYS = {"name", "type", "serial"}


# -- loading ---------------------------------------------------------------------------------------
def load_assembly(source) -> Assembly:
    """An :class:`Assembly` from an AIM file (YAML, or JSON for ``*.json``) or a mapping.

    The mapping (or file) is in the matrix form (key ``aim``) or the keyed form (key ``modules``);
    see the module docstring. Raises :class:`InvalidValueError` / :class:`UnknownNameError`
    naming the row or column at fault and what is allowed.
    """
    if isinstance(source, Mapping):
        return _from_mapping(source, "assembly", "AIM")
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.is_file():
            raise ModcalError(f"AIM file {str(source)!r} does not exist")
        try:
            text = path.read_text(encoding="utf-8")
            data = json.loads(text) if path.suffix.lower() == ".json" else load_yaml(text)
        except (OSError, UnicodeDecodeError) as err:
            raise ModcalError(f"cannot read AIM file {str(path)!r}: {err}") from None
        except json.JSONDecodeError as err:
            raise InvalidValueError(f"AIM file {str(path)!r} is not valid JSON: {err}") from None
        except yaml.YAMLError as err:
            raise InvalidValueError(
                f"AIM file {str(path)!r} is not valid YAML: {yaml_problem(err)}"
            ) from None
        if not isinstance(data, Mapping):
            raise InvalidValueError(
                f"AIM file {str(path)!r} must hold a mapping with 'aim' (matrix form) or "
                "'modules' and 'connections' (keyed form)"
            )
        try:
            return _from_mapping(data, path.stem, f"AIM file {str(path)!r}")
        except (InvalidValueError, UnknownNameError) as err:
            raise type(err)(f"{path}: {err}") from None
    raise InvalidValueError(
        f"cannot load an AIM from a {type(source).__name__}; give a file path or a mapping"
    )


def _from_mapping(data: Mapping, default_name: str, where: str) -> Assembly:
    if "moduleOrder" in data or "moduleSet" in data:
        raise InvalidValueError(
            f"{where} is a Timor assembly (moduleSet, moduleOrder); aim2urdf, simulate and "
            "calibrate read it, but a kit (--kit, calibrate-kit) takes AIMs only"
        )
    name = data.get("name", default_name)
    if "aim" in data:
        check_keys(data, _MATRIX_KEYS, where, "matrix")
        return _from_matrix(data, str(name) if name is not None else default_name)
    if "modules" in data:
        check_keys(data, _KEYED_KEYS, where, "keyed")
        return _from_keyed(data, str(name) if name is not None else default_name)
    raise InvalidValueError(
        f"{where} has neither 'aim' (matrix form: links, joints, aim) nor 'modules' (keyed "
        f"form: modules, connections); keys found: {sorted(map(str, data))}"
    )


def _type_name(value, what: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise InvalidValueError(
            f"{what} has the type {value!r}; a type is a catalog name such as Lr1 or Jr1"
        )
    return value.strip()


def _matrix_parts(data: Mapping) -> tuple[list, list, list]:
    """The matrix form's ``aim`` rows, ``links`` and ``joints`` (types taken from the paper's
    augmented matrix when ``links`` and ``joints`` are both absent)."""
    aim, links, joints = data.get("aim"), data.get("links"), data.get("joints")
    if not isinstance(aim, list) or not aim or not all(isinstance(r, list) for r in aim):
        raise InvalidValueError("'aim' must be a list of rows, each a list of port vectors or 0")
    if (
        links is None and joints is None
    ):  # the paper's augmented matrix: types in the last row and column
        width = len(aim[0])
        for i, row in enumerate(aim):
            if len(row) != width:
                raise InvalidValueError(
                    f"row {i} of the augmented AIM has {counted(len(row), 'entry')}; every row "
                    f"needs {width} (the matrix is ragged)"
                )
        if len(aim) < 2 or width < 1:
            raise InvalidValueError(
                "an augmented AIM needs the joint-type row and the link-type column"
            )
        links, joints = [row[-1] for row in aim[:-1]], aim[-1][:-1]
        if parse_port(aim[-1][-1], "augmented AIM corner") is not None:
            raise InvalidValueError(
                f"the corner of the augmented AIM is {aim[-1][-1]!r}; it must be 0"
            )
        aim = [row[:-1] for row in aim[:-1]]
    elif links is None or joints is None:
        raise InvalidValueError(
            "the matrix form needs both 'links' (the link-type column) and 'joints' (the "
            "joint-type row), or neither (the paper's augmented matrix in 'aim')"
        )
    if not isinstance(links, list) or not isinstance(joints, list):
        raise InvalidValueError("'links' and 'joints' must be lists of type names")
    return aim, links, joints


def _from_matrix(data: Mapping, name: str) -> Assembly:
    aim, links, joints = _matrix_parts(data)
    module_types = []
    for i, t in enumerate(links):
        t = _type_name(t, f"row {i}")
        if _BASE_NOTE.search(t):
            if i:
                raise InvalidValueError(f"row {i} has the type {t!r}; only row 0 is the base")
            t = _BASE_NOTE.sub("", t)
        module_types.append(t)
    joint_types = [_type_name(t, f"column {j + 1}") for j, t in enumerate(joints)]
    if len(aim) != len(module_types):
        raise InvalidValueError(
            f"'aim' has {len(aim)} rows but 'links' lists {len(module_types)} module types; "
            "one row per module"
        )
    ports = []
    for i, row in enumerate(aim):
        if len(row) != len(joint_types):
            raise InvalidValueError(
                f"row {i} (v{i}, {module_types[i]}) has {counted(len(row), 'entry')}; every row "
                f"needs {len(joint_types)}, one per joint in 'joints' (the matrix is ragged)"
            )
        ports.append(
            tuple(
                parse_port(v, f"row {i} (v{i}), column {j + 1} (e{j + 1})")
                for j, v in enumerate(row)
            )
        )
    return Assembly(
        name,
        tuple(f"v{i}" for i in range(len(module_types))),
        tuple(module_types),
        tuple(f"e{j + 1}" for j in range(len(joint_types))),
        tuple(joint_types),
        tuple(ports),
        _serials(data.get("link_serials"), "link_serials", len(module_types)),
        _serials(data.get("joint_serials"), "joint_serials", len(joint_types)),
    )


def _serials(values, key: str, count: int) -> tuple:
    """The matrix form's serial list (one per row or column, null where unknown); () when absent."""
    if values is None:
        return ()
    if not isinstance(values, list) or len(values) != count:
        raise InvalidValueError(
            f"'{key}' must list {count} serials (null where unknown), one per "
            f"{'link' if key == 'link_serials' else 'joint'}; it is {values!r}"
        )
    return tuple(None if v is None else _serial(v, f"{key}[{k}]") for k, v in enumerate(values))


def _serial(value, where: str) -> str:
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise InvalidValueError(f"{where}: serial {value!r} is not a string")
    return str(value)


def _module_entry(name: str, value) -> tuple[str, str | None]:
    """A keyed-form module: ``Lr1`` or ``{type: Lr1, serial: R-001}``."""
    if isinstance(value, Mapping):
        check_keys(value, _MODULE_KEYS - {"name"}, f"module {name!r}")
        serial = value.get("serial")
        return _type_name(
            value.get("type"), f"module {name!r}"
        ), None if serial is None else _serial(serial, f"module {name!r}")
    return _type_name(value, f"module {name!r}"), None


def _from_keyed(data: Mapping, name: str) -> Assembly:
    items = _keyed_modules(data.get("modules"))
    modules = tuple(k for k, _ in items)
    entries = [_module_entry(k, v) for k, v in items]
    index = {m: i for i, m in enumerate(modules)}
    connections = data.get("connections", [])
    if connections is None:
        connections = []
    if not isinstance(connections, list):
        raise InvalidValueError(
            "'connections' must be a list of {name, type, ports: {module: '(a,b)', ...}}"
        )
    parsed = [_connection(k, entry, index) for k, entry in enumerate(connections, start=1)]
    rows = tuple(tuple(c[3][i] for c in parsed) for i in range(len(modules)))
    return Assembly(
        name,
        modules,
        tuple(t for t, _ in entries),
        tuple(c[0] for c in parsed),
        tuple(c[1] for c in parsed),
        rows,
        tuple(s for _, s in entries),
        tuple(c[2] for c in parsed),
    )


def _keyed_modules(raw: object) -> list[tuple[str, object]]:
    """The keyed form's ``modules`` as (name, entry) pairs in row order."""
    if isinstance(raw, Mapping):
        items = [(str(k), v) for k, v in raw.items()]
    elif isinstance(raw, list) and all(
        isinstance(e, Mapping) and {"name", "type"} <= set(e) <= _MODULE_KEYS for e in raw
    ):
        items = [(str(e["name"]), {k: v for k, v in e.items() if k != "name"}) for e in raw]
    else:
        raise InvalidValueError(
            "'modules' must map module names to types ({base: Lr1, arm: Lc1} or "
            "{base: {type: Lr1, serial: R-001}}) or list {name, type[, serial]} entries; the "
            "first module is the base"
        )
    if not items:
        raise InvalidValueError("'modules' is empty; the base module at least is needed")
    return items


def _connection(
    k: int, entry: object, index: Mapping[str, int]
) -> tuple[str, str, str | None, list[Port | None]]:
    """Connection ``k`` of the keyed form: its name, type, serial and AIM column."""
    if not isinstance(entry, Mapping):
        raise InvalidValueError(
            f"connection {k} is a {type(entry).__name__}; expected a mapping {{name, type, "
            "ports: {module: '(a,b)', module: '(a,b)'}}"
        )
    check_keys(entry, _CONNECTION_KEYS, f"connection {k}")
    if "ports" not in entry:
        raise InvalidValueError(
            f"connection {k} has no 'ports' (its keys: {sorted(map(str, entry))}); expected "
            "{name, type, ports: {module: '(a,b)', module: '(a,b)'}}"
        )
    joint = str(entry.get("name", f"e{k}"))
    label = f"connection {k} ({joint})"
    serial = None if entry.get("serial") is None else _serial(entry["serial"], label)
    kind = _type_name(entry.get("type"), label)
    ports = entry["ports"]
    if not isinstance(ports, Mapping):
        raise InvalidValueError(
            f"{label}: 'ports' must map the two module names to their port vectors"
        )
    if len(ports) != 2:
        raise InvalidValueError(
            f"{label} has {counted(len(ports), 'entry')} in 'ports' "
            f"({', '.join(map(str, ports)) or 'none'}); "
            "a joint connects exactly two modules"
        )
    column: list[Port | None] = [None] * len(index)
    for module, value in ports.items():
        if str(module) not in index:
            raise UnknownNameError(
                f"{label}: module {module!r} is not in 'modules'; modules: {', '.join(index)}"
            )
        column[index[str(module)]] = parse_port(value, f"{label}, module {module}")
    return joint, kind, serial, column
