"""A URDF's text read by position, for edits that keep every other byte: the root tag, its
top-level joints' tags and attributes, and the edits that rewrite or add an ``<origin>`` or a
device link (applied in one pass)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from xml.sax.saxutils import escape

from ..exceptions import ModcalError


@dataclass(eq=False)
class Tag:
    """An element of the raw text: positions of its start tag and attribute values."""

    name: str
    end: int  # index just after the start tag's '>'
    attributes: dict[str, tuple[int, int, str]]  # name -> (value start, value end, quote character)
    attributes_end: int  # index just after the last attribute (after the name if none)
    self_closing: bool
    children: list[Tag] = field(default_factory=list)
    close: int | None = None  # index of the end tag's '<' (None when self-closing)


_NAME = re.compile(r"[^\s/>=<\"']+")
_ATTRIBUTE = re.compile(r"""\s+([^\s/>=<"']+)\s*=\s*(?:"([^"]*)"|'([^']*)')""")
_START_END = re.compile(r"\s*(/?)>")
_END_TAG = re.compile(r"</([^\s/>=<\"']+)\s*>")
_REFERENCE = re.compile(r"&(#x[0-9a-fA-F]+|#[0-9]+|lt|gt|amp|quot|apos);")
_ENTITIES = {"lt": "<", "gt": ">", "amp": "&", "quot": '"', "apos": "'"}


def _unreadable(what: str, at: int):
    return ModcalError(f"cannot read the URDF text for editing: {what} at character {at}")


def _skip_to(text: str, marker: str, start: int, what: str, at: int) -> int:
    end = text.find(marker, start)
    if end < 0:
        raise _unreadable(f"unterminated {what}", at)
    return end + len(marker)


def _declaration_end(text: str, i: int) -> int:
    """Index after a ``<!DOCTYPE ...>`` (or other ``<!`` declaration), internal subset included."""
    depth, quote, j = 0, None, i + 2
    while j < len(text):
        c = text[j]
        if quote is not None:
            quote = None if c == quote else quote
        elif text.startswith("<!--", j):
            j = _skip_to(text, "-->", j + 4, "comment", j)
            continue
        elif c in "\"'":
            quote = c
        elif c == "[":
            depth += 1
        elif c == "]":
            depth -= 1
        elif c == ">" and depth <= 0:
            return j + 1
        j += 1
    raise _unreadable("unterminated declaration", i)


def _start_tag(text: str, i: int) -> Tag:
    name = _NAME.match(text, i + 1)
    if name is None:
        raise _unreadable("a tag without a name", i)
    attributes, j = {}, name.end()
    while (m := _ATTRIBUTE.match(text, j)) is not None:
        value = 2 if m.group(2) is not None else 3
        attributes[m.group(1)] = (m.start(value), m.end(value), text[m.start(value) - 1])
        j = m.end()
    closing = _START_END.match(text, j)
    if closing is None:
        raise _unreadable(f"a malformed <{name.group()}> start tag", i)
    return Tag(name.group(), closing.end(), attributes, j, closing.group(1) == "/")


def scan(text: str) -> Tag:
    """The element tree of the raw text (root element returned), skipping comments, CDATA,
    processing instructions and the doctype; character data is not kept."""
    stack: list[Tag] = []
    root = None
    i = text.find("<")
    while i >= 0:
        if text.startswith("<!--", i):
            j = _skip_to(text, "-->", i + 4, "comment", i)
        elif text.startswith("<![CDATA[", i):
            j = _skip_to(text, "]]>", i + 9, "CDATA section", i)
        elif text.startswith("<?", i):
            j = _skip_to(text, "?>", i + 2, "processing instruction", i)
        elif text.startswith("<!", i):
            j = _declaration_end(text, i)
        elif text.startswith("</", i):
            m = _END_TAG.match(text, i)
            if m is None or not stack or stack[-1].name != m.group(1):
                raise _unreadable("an unmatched end tag", i)
            stack.pop().close = i
            j = m.end()
        else:
            tag = _start_tag(text, i)
            if stack:
                stack[-1].children.append(tag)
            elif root is None:
                root = tag
            else:
                raise _unreadable("a second root element", i)
            if not tag.self_closing:
                stack.append(tag)
            j = tag.end
        i = text.find("<", j)
    if root is None or stack:
        raise _unreadable(
            "no root element" if root is None else f"unclosed <{stack[-1].name}>", len(text)
        )
    return root


def _unescape(raw: str) -> str:
    """An attribute's value as an XML parser reads it (line ends and whitespace normalised,
    references resolved)."""
    raw = re.sub(r"[\t\n\r]", " ", raw.replace("\r\n", "\n"))

    def resolve(m: re.Match[str]) -> str:
        ref = m.group(1)
        if ref.startswith("#x"):
            return chr(int(ref[2:], 16))
        return chr(int(ref[1:])) if ref.startswith("#") else _ENTITIES[ref]

    return _REFERENCE.sub(resolve, raw)


def top_level_joints(text: str, root: Tag) -> dict[str, Tag]:
    out: dict[str, Tag] = {}
    for tag in root.children:
        if tag.name == "joint" and "name" in tag.attributes:
            start, end, _ = tag.attributes["name"]
            name = _unescape(text[start:end])
            if name in out:
                raise ModcalError(f"the URDF has two top-level joints named {name!r}")
            out[name] = tag
    return out


def _leading_space(text: str, start: int) -> str:
    """The whitespace from ``start`` to the next markup ('' if there is other text)."""
    end = text.find("<", start)
    space = text[start : end if end >= 0 else len(text)]
    return space if not space.strip() else ""


def origin_edits(text: str, joint: Tag, values: dict[str, str]) -> list[tuple[int, int, str]]:
    """(start, end, new text) edits writing ``values`` (xyz, rpy) into the joint's ``<origin>``."""
    origin = next((tag for tag in joint.children if tag.name == "origin"), None)
    if origin is None:
        element = f'<origin xyz="{values["xyz"]}" rpy="{values["rpy"]}"/>'
        if joint.self_closing:  # <joint .../> -> <joint ...><origin .../></joint>
            return [(joint.end - 2, joint.end, f">{element}</{joint.name}>")]
        return [(joint.end, joint.end, _leading_space(text, joint.end) + element)]
    edits = [
        (start, end, values[key])
        for key, (start, end, _) in origin.attributes.items()
        if key in values
    ]
    missing = [key for key in values if key not in origin.attributes]
    if missing:
        quote = list(origin.attributes.values())[-1][2] if origin.attributes else '"'
        added = "".join(f" {key}={quote}{values[key]}{quote}" for key in missing)
        edits.append((origin.attributes_end, origin.attributes_end, added))
    return edits


def device_edit(
    text: str, root: Tag, device: tuple[str, str, str], values: dict[str, str]
) -> tuple[int, int, str]:
    """The device link and joint, inserted after the root's last child and indented like it."""
    link, joint, old_root = (escape(name, {'"': "&quot;"}) for name in device)
    indent = _leading_space(text, root.end) or "\n  "
    step = indent.rsplit("\n", 1)[-1] if "\n" in indent else ""
    inner = indent + (step or "  ") if "\n" in indent else indent
    block = (
        f'{indent}<link name="{link}"/>{indent}<joint name="{joint}" type="fixed">'
        f'{inner}<parent link="{link}"/>{inner}<child link="{old_root}"/>'
        f'{inner}<origin xyz="{values["xyz"]}" rpy="{values["rpy"]}"/>{indent}</joint>'
    )
    if root.close is None:  # <robot .../>
        return (root.end - 2, root.end, f">{block}\n</{root.name}>")
    at = root.close
    while at > root.end and text[at - 1] in " \t\r\n":
        at -= 1
    return (at, at, block)


def apply_edits(text: str, edits: list[tuple[int, int, str]]) -> str:
    parts: list[str] = []
    position = 0
    for start, end, new in sorted(edits, key=lambda e: (e[0], e[1])):
        if start < position:
            raise ModcalError(
                "overlapping edits of the URDF text (a modcal_pin bug; please report it)"
            )
        parts.extend((text[position:start], new))
        position = end
    parts.append(text[position:])
    return "".join(parts)
