"""XML text <-> a small element tree that remembers line numbers, and the error collector.

ElementTree drops line numbers, so the scene reader uses its own `Node`, built by expat with
`CurrentLineNumber` recorded at each start tag. `to_xml` writes a tree back (the resolved
scene). `Problems` collects every error and warning found, each prefixed with
"file:line: element <tag name=...>".
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional
from xml.parsers import expat
from xml.sax.saxutils import escape, quoteattr

from taichi_sph.errors import InputError


@dataclass(eq=False)
class Node:
    """One XML element: tag, raw attribute strings, children, and where it came from."""

    tag: str
    attrib: dict = field(default_factory=dict)
    line: int = 0
    children: list = field(default_factory=list)
    parent: Optional["Node"] = None
    overridden: dict = field(default_factory=dict)   # attribute -> the override that set it
    comment: Optional[str] = None                    # written before the element by to_xml

    def in_body(self) -> bool:
        """A primitive (or another child) of a <body>."""
        return self.parent is not None and self.parent.tag == "body"

    def label(self) -> str:
        """'<body name="plate">', '<slice name="axis">', '<solver>'. A child of a body is
        labelled by its body (messages name the body, their line points at the primitive)."""
        if self.in_body():
            return self.parent.label()
        name = self.attrib.get("name")
        return f'<{self.tag} name="{name}">' if name is not None else f"<{self.tag}>"

    def add(self, child: "Node") -> "Node":
        child.parent = self
        self.children.append(child)
        return child

    def children_named(self, tag: str) -> list:
        return [child for child in self.children if child.tag == tag]


class _DoctypeRefused(Exception):
    """Raised from expat's DOCTYPE handler: stops the parse before any declaration is read."""


DOCTYPE_REFUSED = ("a DOCTYPE is not allowed in a scene file (no document type, entity "
                   "declarations or external references: write every value out)")


def parse_xml(text, source: str) -> Node:
    """Parse XML text (str or bytes) into Nodes; malformed XML raises InputError with its line.

    A DOCTYPE is refused where it starts, before its declarations are read: expat would expand
    internal entities (a "billion laughs" file grows without bound) and entity references
    would be values nobody sees in the file."""
    parser = expat.ParserCreate()
    stack: list = []
    roots: list = []
    stray_text: list = []

    def start(tag, attrib):
        node = Node(tag, dict(attrib), parser.CurrentLineNumber)
        if stack:
            stack[-1].add(node)
        else:
            roots.append(node)
        stack.append(node)

    def end(tag):
        stack.pop()

    def characters(data):
        if data.strip() and stack and not stray_text:
            stray_text.append((parser.CurrentLineNumber, stack[-1], data.strip()))

    def refuse_doctype(*_):
        raise _DoctypeRefused(parser.CurrentLineNumber)

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = characters
    parser.StartDoctypeDeclHandler = refuse_doctype
    try:
        parser.Parse(text, True)
    except _DoctypeRefused as refused:
        raise InputError([f"{source}:{refused.args[0]}: {DOCTYPE_REFUSED}"]) from None
    except expat.ExpatError as error:
        reason = f"{expat.ErrorString(error.code)} (column {error.offset + 1})"
        raise InputError([f"{source}:{error.lineno}: malformed XML: {reason}"]) from None
    except (LookupError, ValueError) as error:
        # expat asks Python for an encoding it does not know itself: unknown names raise
        # LookupError, multi-byte ones (utf-32, shift_jis) ValueError; the declaration that
        # names it is the first thing in the file
        raise InputError([f"{source}:1: malformed XML: unsupported encoding in the XML "
                          f"declaration ({error}); write the file in UTF-8"]) from None
    if stray_text:
        line, node, data = stray_text[0]
        raise InputError([f"{source}:{line}: element {node.label()}: unexpected text "
                          f"'{data[:40]}' (values go into attributes)"])
    return roots[0]


def to_xml(root: Node) -> str:
    """The tree as indented XML text (attributes in insertion order)."""
    lines = ['<?xml version="1.0" encoding="utf-8"?>']

    def write(node: Node, depth: int):
        pad = "  " * depth
        if node.comment:
            lines.append(f"{pad}<!-- {escape(node.comment).replace('--', '- -')} -->")
        attrs = "".join(f" {k}={quoteattr(str(v))}" for k, v in node.attrib.items())
        if not node.children:
            lines.append(f"{pad}<{node.tag}{attrs}/>")
            return
        lines.append(f"{pad}<{node.tag}{attrs}>")
        for child in node.children:
            write(child, depth + 1)
        lines.append(f"{pad}</{node.tag}>")

    write(root, 0)
    return "\n".join(lines) + "\n"


class Problems:
    """Collects error and warning messages; `raise_if_any` raises them all at once."""

    def __init__(self, source: str):
        self.source = source
        self.errors: list = []
        self.warnings: list = []
        self.failed: set = set()          # nodes with at least one error
        self._lines: list = []            # line of each error, to sort them

    def _where(self, node: Optional[Node], attribute: Optional[str]) -> str:
        if node is None:
            return f"{self.source}"
        text = f"{self.source}:{node.line}: element {node.label()}"
        if attribute is not None:
            text += f": attribute '{attribute}'"
            if attribute in node.overridden:
                text += f" (set by {node.overridden[attribute]})"
        return text

    def error(self, node: Optional[Node], message: str, attribute: Optional[str] = None,
              name_the_primitive: bool = True):
        """Record "file:line: element <...>: attribute '...': message". For a primitive the
        element is its body and " (in <box>)" ends the message."""
        self._lines.append(node.line if node is not None else 0)
        if node is not None and node.in_body() and name_the_primitive:
            message += f" (in <{node.tag}>)"
        self.errors.append(f"{self._where(node, attribute)}: {message}")
        if node is not None:
            self.failed.add(node)

    def warn(self, node: Optional[Node], message: str):
        self.warnings.append(f"{self._where(node, None)}: warning: {message}")

    def plain_error(self, message: str):
        """An error that belongs to no element (an override on the command line)."""
        self._lines.append(0)
        self.errors.append(message)

    def count(self) -> int:
        return len(self.errors)

    def raise_if_any(self):
        """Raise InputError with every error, in file order (errors of no line first)."""
        if self.errors:
            order = sorted(range(len(self.errors)), key=lambda i: self._lines[i])
            raise InputError([self.errors[i] for i in order])
