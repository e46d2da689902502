"""A URDF checked before Pinocchio reads it: what Pinocchio accepts but a robot cannot be (a moving
joint without a usable axis, a link with two parents), and what urdfdom refuses with only a console
line and "not a valid URDF model" (unknown links and joint types, numbers that are not numbers,
missing limits, no single root). Each problem is an :class:`InvalidValueError` naming the file, the
element and what is allowed; :func:`urdfdom_messages` keeps urdfdom's own console lines for the
message of anything left.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from collections.abc import Iterator

from lxml import etree

from ..exceptions import InvalidValueError

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
MOVING_JOINTS = ("revolute", "continuous", "prismatic")
LIMITED_JOINTS = ("revolute", "prismatic")


def _numbers(text: str | None, n: int) -> list[float] | None:
    """``n`` finite numbers from an attribute's text, or None."""
    try:
        values = [float(v) for v in (text or "").split()]
    except ValueError:
        return None
    return values if len(values) == n and all(map(math.isfinite, values)) else None


def check_urdf(text: str, source: str | None = None) -> None:
    """Raise an InvalidValueError for the first problem of the URDF ``text`` (``source``: its
    file)."""
    where = f"the URDF{f' {source}' if source else ''}"
    try:
        robot = etree.fromstring(text.encode("utf-8"))
    except etree.XMLSyntaxError as err:
        raise InvalidValueError(f"{where} is not valid XML: {err}") from None
    if robot.tag != "robot":
        raise InvalidValueError(f"{where} has the root element <{robot.tag}>; expected <robot>")
    links = [link.get("name") for link in robot.findall("link")]
    if not links:
        raise InvalidValueError(f"{where} has no <link>; a robot needs at least one")
    _unique(links, "link", where)
    _check_numbers(robot, where)
    parents: dict[str, str] = {}
    joints = robot.findall("joint")
    _unique([j.get("name") for j in joints], "joint", where)
    for joint in joints:
        _check_joint(joint, set(links), parents, where)
    roots = [link for link in links if link not in parents]
    if len(roots) != 1:
        found = (
            f"{len(roots)} root links ({', '.join(roots[:5])})"
            if roots
            else "no root link (the joints form a cycle)"
        )
        raise InvalidValueError(
            f"{where} has {found}; a URDF is one tree: every link but the root is the child of "
            "one joint"
        )


def mimic_joints(text: str, source: str | None = None) -> tuple[tuple[str, str, float, float], ...]:
    """The URDF's ``<mimic>`` joints as (follower, leader, multiplier, offset) (defaults 1 and 0); a
    leader that is not a joint, or a multiplier or offset that is not a finite number, is an
    :class:`InvalidValueError`. Text that does not parse has none (:func:`check_urdf` says why)."""
    where = f"the URDF{f' {source}' if source else ''}"
    try:
        robot = etree.fromstring(text.encode("utf-8"))
    except etree.XMLSyntaxError:
        return ()
    joints = {j.get("name") for j in robot.findall("joint")}
    out = []
    for joint in robot.findall("joint"):
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        multiplier, offset = (
            _numbers(mimic.get(key) or default, 1)
            for key, default in (("multiplier", "1"), ("offset", "0"))
        )
        if mimic.get("joint") not in joints or multiplier is None or offset is None:
            raise InvalidValueError(
                f"{where}: joint {joint.get('name')!r} has <mimic joint={mimic.get('joint')!r} "
                f"multiplier={mimic.get('multiplier')!r} offset={mimic.get('offset')!r}>; it must "
                "name another joint, with finite numbers"
            )
        out.append((str(joint.get("name")), str(mimic.get("joint")), multiplier[0], offset[0]))
    return tuple(out)


def _unique(names, what: str, where: str) -> None:
    seen = set()
    for name in names:
        if not name:
            raise InvalidValueError(
                f"{where} has a <{what}> without a name; every {what} needs a unique name"
            )
        if name in seen:
            raise InvalidValueError(
                f"{where} defines the {what} {name!r} twice; {what} names must be unique"
            )
        seen.add(name)


def _check_numbers(robot, where: str) -> None:
    """Every ``<origin>`` xyz/rpy of the links and joints is three finite numbers, every mass and
    inertia value finite."""
    elements = robot.findall("link") + robot.findall("joint")
    for origin in (o for e in elements for o in e.iter("origin")):
        for key in ("xyz", "rpy"):
            if origin.get(key) is not None and _numbers(origin.get(key), 3) is None:
                owner = origin.getparent()
                raise InvalidValueError(
                    f"{where}: <{owner.tag} name={owner.get('name')!r}> has <origin {key}="
                    f"{origin.get(key)!r}>; expected three finite numbers (m or rad)"
                )
    for element, keys in (
        ("mass", ("value",)),
        ("inertia", ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")),
    ):
        for node in (n for e in elements for n in e.iter(element)):
            for key in keys:
                if node.get(key) is not None and _numbers(node.get(key), 1) is None:
                    raise InvalidValueError(
                        f"{where}: <{element} {key}={node.get(key)!r}>; expected a finite number"
                    )


def _check_joint(joint, links: set, parents: dict, where: str) -> None:
    name, kind = joint.get("name"), joint.get("type")
    if kind not in JOINT_TYPES:
        raise InvalidValueError(
            f"{where}: joint {name!r} has the type {kind!r}; allowed: {', '.join(JOINT_TYPES)}"
        )
    ends = {}
    for end in ("parent", "child"):
        element = joint.find(end)
        link = element.get("link") if element is not None else None
        if link not in links:
            given = (
                f"names the {end} link {link!r}, which is not defined"
                if link
                else f"has no <{end} link=...>"
            )
            raise InvalidValueError(
                f"{where}: joint {name!r} {given}; every joint names a parent and a child "
                "<link> of the robot"
            )
        ends[end] = link
    axis = joint.find("axis")
    if kind in MOVING_JOINTS and axis is not None:
        vector = _numbers(axis.get("xyz") or "1 0 0", 3)
        if vector is None or math.hypot(*vector) < 1e-12:
            raise InvalidValueError(
                f"{where}: {kind} joint {name!r} has the axis {axis.get('xyz')!r}; a moving joint "
                "needs three finite numbers of nonzero length"
            )
    limit = joint.find("limit")
    if kind in LIMITED_JOINTS and limit is None:
        raise InvalidValueError(
            f"{where}: {kind} joint {name!r} has no <limit>; give <limit lower=... upper=... "
            "effort=... velocity=...> (rad or m)"
        )
    if limit is not None:
        for key in ("lower", "upper", "effort", "velocity"):
            value = limit.get(key)
            if (value is None and key in ("effort", "velocity")) or (
                value is not None and _numbers(value, 1) is None
            ):
                raise InvalidValueError(
                    f"{where}: joint {name!r} has <limit {key}={value!r}>; lower and upper are "
                    "finite numbers if given, effort and velocity are required finite numbers"
                )
    if ends["child"] in parents:
        raise InvalidValueError(
            f"{where}: link {ends['child']!r} is the child of two joints, "
            f"{parents[ends['child']]!r} and {name!r}; a URDF is a tree, every link has one "
            "parent joint"
        )
    parents[ends["child"]] = str(name)


@contextlib.contextmanager
def urdfdom_messages() -> Iterator[list[str]]:
    """Inside: what C++ code writes to the process's stderr (urdfdom's "Error: ..." lines) goes to a
    buffer instead; the list yielded holds its non-empty lines afterwards."""
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as buffer:
        os.dup2(buffer.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            buffer.seek(0)
            text = buffer.read().decode("utf-8", "replace")
            lines.extend(line.strip() for line in text.splitlines() if line.strip())
