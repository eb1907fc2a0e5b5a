"""Load BehaviorTree.CPP v4 XML trees with py_trees' parser, after checking them ourselves.

py_trees 2.6's parser builds the tree; before it runs, every element is checked so that a user's
mistake (malformed XML, an unknown node, an unknown attribute, a port value of the wrong type,
a required port left unwired) ends in one message naming the file, the line and the node.
"""

from __future__ import annotations

import inspect
import re
import xml.etree.ElementTree as ET
import xml.parsers.expat
from pathlib import Path

import py_trees
from py_trees.parsers import behaviour_tree_xml as btxml
from py_trees.ports_utils import convert_str_to_type

import behaviours
from autonomy.errors import UserError

COMPOSITES = {"Sequence": {"name", "memory"}, "Selector": {"name", "memory"},
              "Fallback": {"name", "memory"}, "Parallel": {"name", "policy", "synchronise"}}
STRUCTURE = {"root", "BehaviorTree", "SubTree", "TreeNodesModel", "Include", "Import"}


def _element_lines(text: str) -> list[int]:
    """Line number of every element start tag, in document order."""
    lines: list[int] = []
    p = xml.parsers.expat.ParserCreate()
    p.StartElementHandler = lambda name, attrs: lines.append(p.CurrentLineNumber)
    p.Parse(text, True)
    return lines


def decorator_tags() -> dict[str, type]:
    """py_trees decorators usable as XML tags (the parser matches them case-insensitively)."""
    return {cls.__name__: cls for cls in btxml.DECORATOR_NODES.values()}


def check_tree(path: Path) -> ET.Element:
    """Parse and check a tree file; return its root element. Raises UserError."""
    if not path.exists():
        raise UserError(f"{path}: tree file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, IsADirectoryError) as e:
        raise UserError(f"{path}: cannot read the tree as UTF-8 XML text ({e.__class__.__name__})") from None
    try:
        root = ET.fromstring(text)
        lines = _element_lines(text)
    except (ET.ParseError, xml.parsers.expat.ExpatError) as e:
        raise UserError(f"{path}: not well-formed XML: {e}") from None
    if root.tag != "root":
        raise UserError(f"{path}:1: the top element must be <root BTCPP_format=\"4\">, got <{root.tag}>")
    ids = [bt.attrib.get("ID") for bt in root.findall("BehaviorTree")]
    if not ids:
        raise UserError(f"{path}: no <BehaviorTree ID=\"...\"> in the file")
    main = main_tree_id(root)
    if main not in ids:
        if main is None:
            raise UserError(f"{path}: {len(ids)} <BehaviorTree> elements and no main_tree_to_execute; "
                            f"say which to run, e.g. <root BTCPP_format=\"4\" main_tree_to_execute=\"{ids[0]}\">")
        raise UserError(f"{path}: main_tree_to_execute={main!r} names no <BehaviorTree>; trees here: {ids}")
    for bt in root.findall("BehaviorTree"):
        if len(bt) == 0:
            raise UserError(f"{path}: <BehaviorTree ID=\"{bt.attrib.get('ID')}\"> is empty; it needs one node "
                            "(e.g. a <Sequence>) at its top")
        if len(bt) > 1:
            raise UserError(f"{path}: <BehaviorTree ID=\"{bt.attrib.get('ID')}\"> has {len(bt)} top nodes; "
                            "it takes one (wrap them in a <Sequence> or <Fallback>)")
    decorators = decorator_tags()
    known = sorted(set(behaviours.NODES) | set(COMPOSITES) | set(decorators))
    for elem, line in zip(root.iter(), lines):
        tag = elem.tag
        where = f"{path}:{line}: <{tag}"
        if "name" in elem.attrib:
            where += f" name=\"{elem.attrib['name']}\""
        where += ">"
        if tag in STRUCTURE:
            if tag == "SubTree" and elem.attrib.get("ID") not in ids:
                raise UserError(f"{where}: SubTree ID {elem.attrib.get('ID')!r} names no <BehaviorTree>; trees: {ids}")
            continue
        if tag in COMPOSITES:
            _check_attrs(where, elem, COMPOSITES[tag])
            if tag != "Parallel" and elem.attrib.get("memory", "true").lower() not in ("true", "false"):
                raise UserError(f"{where}: memory must be \"true\" or \"false\", got {elem.attrib['memory']!r}")
            if len(elem) == 0:
                raise UserError(f"{where}: a {tag} needs at least one child")
            continue
        if tag in decorators:
            if len(elem) != 1:
                raise UserError(f"{where}: a decorator takes exactly one child, found {len(elem)}")
            continue
        cls = behaviours.NODES.get(tag)
        if cls is None:
            raise UserError(f"{where}: unknown node; known nodes: {', '.join(known)}")
        if len(elem):
            raise UserError(f"{where}: {tag} is a leaf node and takes no children")
        ports = {**cls.INPUT_PORTS, **cls.OUTPUT_PORTS}
        _check_attrs(where, elem, set(ports) | {"name"})
        for name, info in ports.items():
            value = elem.attrib.get(name)
            if value is None:
                if name in cls.INPUT_PORTS and info.required and not info.has_default:
                    raise UserError(f"{where}: required port {name} ({_type_name(info.data_type)}) is not set; "
                                    f"wire it, e.g. {name}=\"{{{name}}}\"")
                if name in cls.OUTPUT_PORTS:
                    raise UserError(f"{where}: output port {name} is not wired; write {name}=\"{{{name}}}\"")
                continue
            if value.startswith("{") and value.endswith("}"):
                continue
            if name in cls.OUTPUT_PORTS:
                raise UserError(f"{where}: output port {name} must name a blackboard key like \"{{{name}}}\", got {value!r}")
            try:
                ok, _ = convert_str_to_type(value, info.data_type)
            except (ValueError, TypeError):
                ok = False
            if not ok or not _simple(info.data_type):
                raise UserError(f"{where}: port {name}={value!r} is not a {_type_name(info.data_type)}")
    return root


def main_tree_id(root: ET.Element) -> str | None:
    """The BehaviorTree to run: ``main_tree_to_execute``, else the only one in the file."""
    ids = [bt.attrib.get("ID") for bt in root.findall("BehaviorTree")]
    return root.attrib.get("main_tree_to_execute") or (ids[0] if len(ids) == 1 else None)


def _simple(t: object) -> bool:
    return t in (int, float, str, bool)


def _type_name(t: object) -> str:
    return getattr(t, "__name__", str(t))


def _check_attrs(where: str, elem: ET.Element, allowed: set[str]) -> None:
    for attr in elem.attrib:
        if attr not in allowed:
            raise UserError(f"{where}: unknown attribute {attr!r}; this node takes {', '.join(sorted(allowed))}")


def load_tree(path: str | Path) -> py_trees.behaviour.Behaviour:
    """Check and build the tree in ``path`` (its main BehaviorTree). Raises UserError."""
    path = Path(path)
    root = check_tree(path)
    try:
        return btxml.parse_behaviour_tree_xml(str(path), main_tree_id=main_tree_id(root),
                                              node_registry=dict(behaviours.NODES))
    except Exception as e:  # noqa: BLE001 -- the parser's own complaints, after our checks: still the user's file
        raise UserError(f"{path}: the tree could not be built: {e}") from None


def describe_nodes() -> str:
    """Every node a tree may use, with its ports and docstring (for ``nestsearch tree nodes``)."""
    out = []
    for tag, cls in sorted(behaviours.NODES.items()):
        doc = inspect.getdoc(cls) or ""
        first = " ".join(doc.split("\n\n")[0].split())  # the whole first paragraph, on one line
        out.append(f"{tag}: {first}")
        for kind, ports in (("in", cls.INPUT_PORTS), ("out", cls.OUTPUT_PORTS)):
            for name, info in ports.items():
                dflt = f" = {info.default_value!r}" if info.has_default else ""
                out.append(f"    {kind:3s} {name}: {_type_name(info.data_type)}{dflt}  {info.description}")
    return "\n".join(out)


_UUID = re.compile(r"_[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$")


def short_name(node: py_trees.behaviour.Behaviour) -> str:
    """A node's own name, without the parser's parent prefix and uuid suffix."""
    return _UUID.sub("", node.name.rsplit(".", 1)[-1])


def render(root: py_trees.behaviour.Behaviour, show_status: bool = False) -> str:
    """The tree as indented text: composites with their kind and memory, leaves by name."""
    marks = {py_trees.common.Status.SUCCESS: "✓", py_trees.common.Status.FAILURE: "✗",
             py_trees.common.Status.RUNNING: "*", py_trees.common.Status.INVALID: "-"}
    lines: list[str] = []

    def walk(n: py_trees.behaviour.Behaviour, depth: int) -> None:
        kind = type(n).__name__
        label = short_name(n)
        if isinstance(n, py_trees.composites.Composite):
            mem = getattr(n, "memory", None)
            label += f"  [{kind}{'' if mem is None else ', memory' if mem else ''}]"
        elif label != kind:
            label += f"  ({kind})"
        status = f" {marks[n.status]}" if show_status else ""
        lines.append("    " * depth + label + status)
        for c in n.children:
            walk(c, depth + 1)

    walk(root, 0)
    return "\n".join(lines)


def show_tree(path: str | Path) -> str:
    """The tree in ``path`` as indented text."""
    return render(load_tree(path))
