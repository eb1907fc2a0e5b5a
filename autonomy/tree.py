"""Load BehaviorTree.CPP v4 XML trees with py_trees' parser, after checking them ourselves.

py_trees 2.6's parser builds the tree; before it runs, every element is checked so that a user's
mistake (malformed XML, an unknown node, an unknown attribute, a port value of the wrong type or
out of range, a required port left unwired, a key nothing writes, a subtree that contains itself)
ends in one message naming the file, the line and the node. BehaviorTree.CPP v4's forms that mean
the same here (Groot2's palette and metadata, reactive composites, its decorators and counts,
``_autoremap``, ``{=}``, its timers on the vehicle's clock) are rewritten as the parser reads them;
the ones that cannot (scripts, a Sleep that would steer nothing) are refused by name. See
docs/editing-trees.md.
"""

from __future__ import annotations

import difflib
import inspect
import re
import xml.etree.ElementTree as ET
import xml.parsers.expat
from pathlib import Path
from typing import NamedTuple

import py_trees
from py_trees.parsers import behaviour_tree_xml as btxml
from py_trees.ports import PortInformation
from py_trees.ports_utils import convert_str_to_type

import behaviours
from autonomy.errors import UserError, did_you_mean
from behaviours import builtin
from behaviours.base import BoundedPort

COMPOSITES = {"Sequence": {"name", "memory"}, "Selector": {"name", "memory"},
              "Fallback": {"name", "memory"}, "Parallel": {"name", "policy", "success_count", "failure_count"},
              "ReactiveSequence": {"name"}, "ReactiveFallback": {"name"}}
PARALLEL_POLICIES = ("success_on_all", "success_on_one")
#: elements nested in one tree file (a mission tree is a few tens deep; Python's recursion is 1000)
MAX_TREE_DEPTH = 200
#: BT.CPP's explicit form of a node: <Action ID="X" .../> for <X .../>
EXPLICIT = {"Action", "Condition", "Control", "Decorator"}
#: BT.CPP's reactive composites tick every child from the first, every tick: py_trees' without memory
REACTIVE = {"ReactiveSequence": "Sequence", "ReactiveFallback": "Fallback"}
STRUCTURE = {"root", "BehaviorTree", "SubTree", "TreeNodesModel", "include"}
#: attributes BT.CPP v4 and Groot2 write for editors and logs only: accepted anywhere, ignored
METADATA = {"_description", "_uid", "_fullpath"}
#: BT.CPP v4's pre- and post-conditions: scripts in BT.CPP's own language, which is not run here
SCRIPTED = {"_skipIf", "_successIf", "_failureIf", "_while", "_onSuccess", "_onFailure", "_onHalted", "_post"}

_D = py_trees.decorators
#: the decorators a tree may use: tag -> (class, its count attribute or None). BT.CPP's names
#: first (ForceSuccess is py_trees' FailureIsSuccess, KeepRunningUntilFailure its
#: SuccessIsRunning), then py_trees' names for the same status rules
DECORATORS: dict[str, tuple[type, str | None]] = {
    "Inverter": (_D.Inverter, None), "ForceSuccess": (_D.FailureIsSuccess, None),
    "ForceFailure": (_D.SuccessIsFailure, None), "KeepRunningUntilFailure": (_D.SuccessIsRunning, None),
    "RetryUntilSuccessful": (builtin.RetryUntilSuccessful, "num_attempts"), "Repeat": (builtin.Repeat, "num_cycles"),
    "Retry": (_D.Retry, "num_failures"), "SuccessIsFailure": (_D.SuccessIsFailure, None),
    "SuccessIsRunning": (_D.SuccessIsRunning, None), "FailureIsSuccess": (_D.FailureIsSuccess, None),
    "FailureIsRunning": (_D.FailureIsRunning, None), "RunningIsFailure": (_D.RunningIsFailure, None),
    "RunningIsSuccess": (_D.RunningIsSuccess, None), "PassThrough": (_D.PassThrough, None),
    "Timeout": (builtin.Timeout, None), "Delay": (builtin.Delay, None),
}
for _tag, (_cls, _) in DECORATORS.items():  # py_trees' parser matches decorator tags in lower case
    btxml.DECORATOR_NODES[_tag.lower()] = _cls
    btxml.PARENT_NODES_TAGS.add(_tag.lower())
#: BT.CPP's leaves that mean the same here
BUILTIN_LEAVES: dict[str, type] = {"AlwaysSuccess": builtin.AlwaysSuccess, "AlwaysFailure": builtin.AlwaysFailure}

_SLEEP = ("is a leaf that steers nothing, so the vehicle would hold whatever course it was last given: to start "
          "a step later wrap it in <Delay delay_msec=\"N\"> (the vehicle holds its last course while it waits), or "
          "act once a mission time has passed with <MissionTimePassed seconds=\"S\">")
#: the timers, which count the vehicle's clock (behaviours.builtin.mission_time_s): tag -> their
#: time attributes, exactly one of which is given (ms, or py_trees' seconds)
TIMERS: dict[str, tuple[str, ...]] = {"Timeout": ("msec", "duration"), "Delay": ("delay_msec",)}
_SCRIPT = "runs BT.CPP scripts, which are not supported"
_BRANCH = "write a Fallback of Sequences, each a condition then its branch"
_BLACKBOARD = "nodes exchange data through their ports only: wire an output port to the key instead"
#: BT.CPP v4 built-ins (and py_trees decorators) a tree may not use, with what to write instead
UNSUPPORTED = {
    "Sleep": _SLEEP,
    "Script": f"{_SCRIPT}; {_BLACKBOARD}", "ScriptCondition": f"{_SCRIPT}; use a condition node",
    "Precondition": f"{_SCRIPT}; put a condition node before the child in a Sequence",
    "SetBlackboard": _BLACKBOARD, "UnsetBlackboard": _BLACKBOARD,
    "SkipUnlessUpdated": _BLACKBOARD, "WaitValueUpdate": _BLACKBOARD, "WasEntryUpdated": _BLACKBOARD,
    "LoopInt": _BLACKBOARD, "LoopDouble": _BLACKBOARD, "LoopString": _BLACKBOARD, "LoopBool": _BLACKBOARD,
    "IfThenElse": _BRANCH, "WhileDoElse": _BRANCH, "ManualSelector": _BRANCH,
    **{f"Switch{n}": f"{_SCRIPT}; {_BRANCH}" for n in range(2, 7)},
    "SequenceWithMemory": "it ticks a failed child again on the next tick, which py_trees cannot do; use Sequence "
                          "(it resumes at the running child) or ReactiveSequence",
    "SequenceStar": "BT.CPP v3's SequenceWithMemory; use Sequence or ReactiveSequence",
    "AsyncSequence": "use Sequence (it only differs for threaded nodes)",
    "AsyncFallback": "use Fallback (it only differs for threaded nodes)",
    "ParallelAll": "use Parallel",
    "RunOnce": "a step done once is written postcondition first: a Fallback of its 'done?' condition and the step",
    "SubTreePlus": "BT.CPP v3; write <SubTree ID=\"...\" _autoremap=\"true\"/> or remap its ports",
    "EternalGuard": "py_trees' EternalGuard takes a Python function; write a Sequence without memory of the "
                    "condition, then the child",
    "Condition": "py_trees' Condition decorator takes a py_trees status; write <Inverter> or a Fallback",
    "OneShot": "py_trees' OneShot takes a py_trees policy; write the step postcondition first: a Fallback of its "
               "'done?' condition and the step",
    "ForEach": _BLACKBOARD, "StatusToBlackboard": _BLACKBOARD, "Count": "py_trees' Count is for its own tests",
}


def _element_lines(text: str) -> list[int]:
    """Line number of every element start tag, in document order."""
    lines: list[int] = []
    p = xml.parsers.expat.ParserCreate()
    p.StartElementHandler = lambda name, attrs: lines.append(p.CurrentLineNumber)
    p.Parse(text, True)
    return lines


def _read_xml(path: Path) -> tuple[ET.Element, list[int]]:
    """Parse one tree file: its root element and the line of every element. Raises UserError."""
    if not path.exists():
        raise UserError(f"{path}: tree file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, IsADirectoryError) as e:
        raise UserError(f"{path}: cannot read the tree as UTF-8 XML text ({e.__class__.__name__})") from None
    if not text.strip():
        raise UserError(f"{path}: the file is empty; a tree file is <root BTCPP_format=\"4\"> with a "
                        "<BehaviorTree ID=\"...\"> in it")
    try:
        root = ET.fromstring(text)
        lines = _element_lines(text)
    except (ET.ParseError, xml.parsers.expat.ExpatError) as e:
        raise UserError(f"{path}: not well-formed XML: {e}") from None
    if root.tag != "root":
        raise UserError(f"{path}:1: the top element must be <root BTCPP_format=\"4\">, got <{root.tag}>")
    _check_depth(path, root, lines)
    fmt = root.attrib.get("BTCPP_format", "4")
    if fmt.strip() != "4":
        raise UserError(f"{path}:{lines[0]}: BTCPP_format=\"{fmt}\": only BehaviorTree.CPP v4 trees are read; "
                        "Groot2 converts older files (File > Open, then save) to BTCPP_format=\"4\"")
    return root, lines


def _check_depth(path: Path, root: ET.Element, lines: list[int]) -> None:
    """Refuse a file whose elements nest deeper than :data:`MAX_TREE_DEPTH`, naming the line of
    the first element too deep (the checks and the builder walk the tree recursively)."""
    stack = [(root, 0)]
    order = {id(e): k for k, e in enumerate(root.iter())}
    while stack:
        elem, depth = stack.pop()
        if depth > MAX_TREE_DEPTH:
            line = lines[order[id(elem)]] if order[id(elem)] < len(lines) else 0
            raise UserError(f"{path}:{line}: <{elem.tag}> is nested {depth} elements deep; at most "
                            f"{MAX_TREE_DEPTH} (limit MAX_TREE_DEPTH): split the tree into SubTrees")
        stack.extend((child, depth + 1) for child in elem)


Origin = dict[int, tuple[Path, int]]  # id(element) -> (file, line), for the messages


def resolve_includes(path: Path, seen: tuple[Path, ...] = (),
                     origin: Origin | None = None) -> tuple[ET.Element, dict[str, Path]]:
    """The tree file with every ``<include path="..."/>`` (BT.CPP v4, relative to the including
    file) replaced by the included file's BehaviorTrees; also which file defines each tree ID.
    ``origin``, when given, is filled with the file and line of every element."""
    root, lines = _read_xml(path)
    if origin is not None:
        origin.update((id(e), (path, line)) for e, line in zip(root.iter(), lines))
    where: dict[str, Path] = {}
    for bt, line in ((e, n) for e, n in zip(root.iter(), lines) if e.tag == "BehaviorTree"):
        bt_id = bt.attrib.get("ID", "").strip()
        if not bt_id:
            raise UserError(f"{path}:{line}: <BehaviorTree> has no ID; write <BehaviorTree ID=\"...\">")
        if bt_id in where:
            raise UserError(f"{path}:{line}: <BehaviorTree ID=\"{bt_id}\"> is defined twice in this file; "
                            "give each tree its own ID")
        where[bt_id] = path
    top = set(map(id, root))
    for elem, line in zip(list(root.iter()), lines):
        if elem.tag in ("Include", "Import"):
            raise UserError(f"{path}:{line}: <{elem.tag}>: write BehaviorTree.CPP's <include path=\"...\"/>")
        if elem.tag == "include" and id(elem) not in top:
            raise UserError(f"{path}:{line}: <include> goes at the top of the file, directly inside <root>, "
                            "not inside a tree")
    line_of = {id(e): n for e, n in zip(root.iter(), lines)}
    for inc in root.findall("include"):
        at = f"{path}:{line_of[id(inc)]}: <include"
        if "ros_pkg" in inc.attrib:
            raise UserError(f"{at} ros_pkg=\"{inc.attrib['ros_pkg']}\">: ROS packages are not searched; give the "
                            "path relative to this file (or an absolute one)")
        rel = inc.attrib.get("path")
        if not rel:
            raise UserError(f"{at}>: needs a path=\"...\" attribute (relative to this file)")
        target = (path.parent / rel).resolve()
        at += f" path=\"{rel}\">"
        if target in seen or target == path.resolve():
            chain = " -> ".join(q.name for q in (*seen, path.resolve(), target))
            raise UserError(f"{at}: an include cycle ({chain})" if target != path.resolve()
                            else f"{at}: includes itself")
        if not target.exists():
            raise UserError(f"{at}: no such file {target}")
        if target.is_dir():
            raise UserError(f"{at}: {target} is a folder, not a tree file")
        sub, sub_where = resolve_includes(target, (*seen, path.resolve()), origin)
        for bt in sub.findall("BehaviorTree"):
            bt_id = bt.attrib.get("ID", "")
            came_from = sub_where.get(bt_id, target)
            if bt_id in where and where[bt_id].resolve() == came_from.resolve():
                continue  # the same file reached twice (two subtrees that both include safety.xml)
            if bt_id in where:
                raise UserError(f"{at}: defines BehaviorTree {bt_id!r} again (already in {where[bt_id]})")
            where[bt_id] = came_from
            root.append(bt)
        root.remove(inc)
    return root, where


def check_tree(path: Path, mission_tree: bool | None = None) -> ET.Element:
    """Parse and check a tree file and the files it includes; return its root element with the
    includes resolved and BT.CPP's forms written as py_trees' parser reads them. Raises UserError
    naming the file, line and node. ``mission_tree``: the tree is flown, so its top-level keys
    must be written by its nodes or the mission loop (None: when it has main_tree_to_execute)."""
    return _checked(path, mission_tree, {})


def _checked(path: Path, mission_tree: bool | None, origin: Origin) -> ET.Element:
    """:func:`check_tree`, filling ``origin`` with every element's file and line."""
    root, where = resolve_includes(path, origin=origin)
    ids = [bt.attrib.get("ID") for bt in root.findall("BehaviorTree")]
    own = [bt.attrib.get("ID", "") for bt in ET.parse(path).getroot().findall("BehaviorTree")]
    main = root.attrib.get("main_tree_to_execute") or (own[0] if len(own) == 1 else None)
    if main is None and not own:
        raise UserError(f"{path}: no <BehaviorTree ID=\"...\"> in the file")
    if main is None:
        raise UserError(f"{path}: {len(own)} <BehaviorTree> elements ({', '.join(own)}) and no "
                        "main_tree_to_execute; say which to run, e.g. <root BTCPP_format=\"4\" "
                        f"main_tree_to_execute=\"{own[0]}\"> (Groot2 leaves it out when it saves: add it back)")
    if main not in ids:
        raise UserError(f"{path}: main_tree_to_execute={main!r} names no <BehaviorTree>; trees here: {ids}")
    _check_file(path, set(where))
    for other in sorted(set(where.values()) - {path}):
        _check_file(other, set(where))
    root.attrib["main_tree_to_execute"] = str(main)
    index = {bt.attrib["ID"]: bt for bt in root.findall("BehaviorTree")}
    _check_recursion(index, origin)
    _normalise(root)
    _expand_autoremap(index)
    _check_remaps(index, origin)
    _check_keys(index, str(main), origin, mission_tree="main_tree_to_execute" in ET.parse(path).getroot().attrib
                if mission_tree is None else mission_tree)
    return root


class _Ref(NamedTuple):
    """What a ``{key}`` stands for in a subtree: a blackboard key, or a value a SubTree tag gave."""

    key: str | None
    value: str = ""
    given_by: ET.Element | None = None
    attr: str = ""


#: the keys the mission loop writes before every tick ({true_source} in simulation only)
PROVIDED = ("vehicle_state", "search", "status", "course", "true_source")


def _check_keys(index: dict[str, ET.Element], main: str, origin: Origin, mission_tree: bool) -> None:
    """Every key a node reads must be written by a node of the tree or, for a mission tree, by
    the mission loop: a key nothing writes is a typo (or a subtree's key left unremapped), and
    reading it would fail in flight, or silently give the port's default.

    Keys are resolved as py_trees' parser resolves them: a key a ``<SubTree>`` tag does not remap
    is the subtree's own. A value a ``<SubTree>`` hands down is checked against the port it
    reaches. A tree without ``main_tree_to_execute`` may be a library of subtrees whose top-level
    keys their includer provides, so its top-level keys are checked only when it is flown."""
    writes: set[str] = set()
    reads: list[tuple[str, str, ET.Element, str, ET.Element | None, set[str]]] = []  # key, as written, node,
    # port, its subtree, the keys that subtree's tag remaps
    serial = iter(range(1 << 30))

    def resolve(value: str, ns: str, mapping: dict[str, _Ref], tag: ET.Element | None = None,
                attr: str = "") -> _Ref:
        m = _KEY.match(value)
        if m is None:
            return _Ref(None, value, tag, attr)
        return mapping.get(m.group(1), _Ref(ns + m.group(1)))

    def walk(elem: ET.Element, ns: str, mapping: dict[str, _Ref], sub: ET.Element | None) -> None:
        for attr, value in elem.attrib.items():
            if value.startswith("{") and value.endswith("}") and not _KEY.match(value):
                raise UserError(f"{_at(elem, origin)}: {attr}=\"{value}\": a blackboard key is one name between "
                                "braces, like \"{search}\"")
        if elem.tag == "SubTree":
            inner = {a: resolve(v, ns, mapping, elem, a) for a, v in elem.attrib.items() if a not in ("ID", "name")}
            walk(index[elem.attrib["ID"]], f"{ns}{elem.attrib['ID']}#{next(serial)}/", inner, elem)
            return
        cls = behaviours.NODES.get(elem.tag)
        if cls is not None:
            for port, value in elem.attrib.items():
                info = cls.INPUT_PORTS.get(port) or cls.OUTPUT_PORTS.get(port)
                if info is None or not _KEY.match(value):
                    continue  # the name, or a value written here: checked with its file
                ref = resolve(value, ns, mapping)
                if ref.key is None:  # a value handed down by a SubTree
                    assert ref.given_by is not None
                    given = f"{_at(ref.given_by, origin)}: {ref.attr}={ref.value!r} reaches port {port} of " \
                            f"{_at(elem, origin)}"
                    if port in cls.OUTPUT_PORTS:
                        raise UserError(f"{given}, an output port: give it a key like \"{{{ref.attr}}}\"")
                    problem = literal_problem(ref.value, info)
                    if problem:
                        raise UserError(f"{given}, which {problem}")
                elif port in cls.OUTPUT_PORTS:
                    writes.add(ref.key)
                else:
                    reads.append((ref.key, value, elem, port, sub, set(mapping)))
        for child in elem:
            walk(child, ns, mapping, sub)

    walk(index[main], "/", {}, None)
    provided = {f"/{k}" for k in PROVIDED}
    for key, written, elem, port, sub, remapped in reads:
        top = key.count("/") == 1
        if key in writes or (top and (key in provided or not mission_tree)):
            continue
        ns, name = key.rsplit("/", 1)
        near = {w.rsplit("/", 1)[1] for w in writes if w.rsplit("/", 1)[0] == ns} | (set(PROVIDED) if top else remapped)
        hint = difflib.get_close_matches(name, near, n=1)
        said = f"{_at(elem, origin)}: port {port}=\"{written}\" reads the key {name}, which "
        if top:
            said += ("no node of the tree writes and the mission loop does not provide (it provides "
                     + ", ".join(f"{{{k}}}" for k in PROVIDED[:-1]) + ", and {true_source} in simulation)")
        else:
            assert sub is not None
            said += (f"is the subtree's own in <SubTree ID=\"{sub.attrib['ID']}\"> ({_at(sub, origin).split(': <')[0]}) "
                     f"and nothing there writes it: remap it on that tag ({name}=\"{{{name}}}\") or write "
                     "_autoremap=\"true\"")
        raise UserError(said + (f"; did you mean {{{hint[0]}}}?" if hint and hint[0] != name else ""))


def _at(elem: ET.Element, origin: Origin) -> str:
    """``file:line: <Tag ID/name>`` for a message about an element of the resolved tree."""
    path, line = origin.get(id(elem), (Path("?"), 0))
    label = "".join(f' {a}="{elem.attrib[a]}"' for a in ("ID", "name") if a in elem.attrib)
    return f"{path}:{line}: <{elem.tag}{label}>"


def _subtrees(bt: ET.Element) -> list[ET.Element]:
    return [e for e in bt.iter("SubTree")]


def _check_recursion(index: dict[str, ET.Element], origin: Origin) -> None:
    """A tree that contains itself, directly or through others, would never stop unfolding."""
    done: set[str] = set()

    def visit(tree_id: str, chain: tuple[str, ...]) -> None:
        for sub in _subtrees(index[tree_id]):
            target = sub.attrib["ID"]
            if target in chain or target == tree_id:
                loop = " -> ".join((*chain, tree_id, target)[list((*chain, tree_id)).index(target):])
                raise UserError(f"{_at(sub, origin)}: the trees contain each other without end ({loop}); "
                                "a SubTree cannot hold its own tree")
            if target not in done:
                visit(target, (*chain, tree_id))
        done.add(tree_id)

    for tree_id in index:
        if tree_id not in done:
            visit(tree_id, ())


def _keys(bt: ET.Element) -> set[str]:
    """The blackboard keys (``{key}``) a tree's own elements name."""
    return {m.group(1) for e in bt.iter() if e is not bt for v in e.attrib.values()
            if (m := _KEY.match(v)) is not None}


def _expand_autoremap(index: dict[str, ET.Element]) -> None:
    """``<SubTree ID="X" _autoremap="true"/>``: every key the subtree uses (and any subtree it
    autoremaps in turn) is the parent's key of the same name, written out as ``key="{key}"``."""
    memo: dict[str, set[str]] = {}

    def used(tree_id: str) -> set[str]:
        if tree_id not in memo:
            keys = _keys(index[tree_id])
            for sub in _subtrees(index[tree_id]):
                if _autoremapped(sub):
                    keys |= used(sub.attrib["ID"]) - set(sub.attrib)
            memo[tree_id] = keys
        return memo[tree_id]

    expand = [(sub, used(sub.attrib["ID"])) for bt in index.values() for sub in _subtrees(bt) if _autoremapped(sub)]
    for bt in index.values():
        for sub in _subtrees(bt):
            sub.attrib.pop("_autoremap", None)
    for sub, keys in expand:
        for key in sorted(keys - set(sub.attrib)):
            sub.attrib[key] = f"{{{key}}}"


def _autoremapped(sub: ET.Element) -> bool:
    return sub.attrib.get("_autoremap", "false").strip().lower() in ("true", "1")


def _check_remaps(index: dict[str, ET.Element], origin: Origin) -> None:
    """Every port a ``<SubTree>`` remaps must be a key its tree uses: else it is a typo and the
    subtree's own key stays unset."""
    for bt in index.values():
        for sub in _subtrees(bt):
            keys = _keys(index[sub.attrib["ID"]])
            for attr in sorted(set(sub.attrib) - {"ID", "name"} - keys):
                raise UserError(f"{_at(sub, origin)}: remaps {attr}, which BehaviorTree {sub.attrib['ID']!r} does not "
                                f"use{did_you_mean(attr, keys, cutoff=0.6)}"
                                + f"; its keys: {', '.join(sorted(keys)) or 'none'}")


def _normalise(root: ET.Element) -> None:
    """BT.CPP's forms, written as py_trees' parser reads them; what only editors read, dropped."""
    for model in root.findall("TreeNodesModel"):
        root.remove(model)
    for elem in root.iter():
        for attr in METADATA & set(elem.attrib):
            del elem.attrib[attr]
        for attr, value in elem.attrib.items():
            if value.strip() == "{=}":  # BT.CPP v4: the key of the port's own name
                elem.attrib[attr] = f"{{{attr}}}"
        if elem.tag in EXPLICIT and "ID" in elem.attrib:
            elem.tag = elem.attrib.pop("ID")
        if elem.tag in REACTIVE:
            elem.tag = REACTIVE[elem.tag]
            elem.attrib["memory"] = "false"
        if elem.tag == "Parallel":  # checked: this cannot fail
            elem.attrib["policy"] = parallel_policy(elem.tag, elem)
            elem.attrib.pop("success_count", None)
            elem.attrib.pop("failure_count", None)


def _check_file(path: Path, known_ids: set[str]) -> None:
    """Check every element of one tree file (its nodes, attributes and ports); ``known_ids`` are
    the BehaviorTree IDs of the whole tree, includes resolved."""
    root, lines = _read_xml(path)
    ids = [bt.attrib.get("ID", "") for bt in root.findall("BehaviorTree")]
    if not ids:
        raise UserError(f"{path}: no <BehaviorTree ID=\"...\"> in the file")
    all_ids = set(ids) | known_ids
    for bt in root.findall("BehaviorTree"):
        if len(bt) == 0:
            raise UserError(f"{path}: <BehaviorTree ID=\"{bt.attrib.get('ID')}\"> is empty; it needs one node "
                            "(e.g. a <Sequence>) at its top")
        if len(bt) > 1:
            raise UserError(f"{path}: <BehaviorTree ID=\"{bt.attrib.get('ID')}\"> has {len(bt)} top nodes; "
                            "it takes one (wrap them in a <Sequence> or <Fallback>)")
    known = sorted(set(behaviours.NODES) | set(COMPOSITES) | set(DECORATORS) | set(BUILTIN_LEAVES))
    model = {id(e) for m in root.iter("TreeNodesModel") for e in m.iter() if e is not m}  # Groot2's palette
    for elem, line in zip(root.iter(), lines):
        if id(elem) in model:
            continue
        if elem.tag in EXPLICIT and "ID" in elem.attrib:  # BT.CPP's <Action ID="X" .../> is <X .../>
            elem.tag = elem.attrib.pop("ID")
        tag = elem.tag
        where = f"{path}:{line}: <{tag}"
        if "name" in elem.attrib:
            where += f" name=\"{elem.attrib['name']}\""
        where += ">"
        stray = [t.strip() for t in (elem.text, *(c.tail for c in elem)) if t and t.strip()]
        if stray and tag not in ("root", "TreeNodesModel", "MetadataFields", "Metadata"):
            raise UserError(f"{where}: stray text {stray[0][:40]!r} inside it; a node takes its values as "
                            "attributes (name=\"value\"), and text is not read")
        scripted = sorted(SCRIPTED & set(elem.attrib))
        if scripted:
            raise UserError(f"{where}: {scripted[0]}=\"{elem.attrib[scripted[0]]}\": BT.CPP's pre- and post-condition "
                            "scripts are not supported; put a condition node before it in a Sequence (or a Fallback "
                            "to skip it), see docs/editing-trees.md")
        if tag in STRUCTURE:
            if tag == "SubTree":
                _check_subtree(where, elem, all_ids)
            if tag == "BehaviorTree":
                _check_attrs(where, elem, {"ID"})
            continue
        if tag in COMPOSITES:
            _check_attrs(where, elem, COMPOSITES[tag])
            if tag != "Parallel" and elem.attrib.get("memory", "true").lower() not in ("true", "false"):
                raise UserError(f"{where}: memory must be \"true\" or \"false\", got {elem.attrib['memory']!r}")
            if len(elem) == 0:
                raise UserError(f"{where}: a {tag} needs at least one child")
            if tag == "Parallel":
                parallel_policy(where, elem)
            continue
        if tag in DECORATORS:
            if len(elem) != 1:
                raise UserError(f"{where}: a decorator takes exactly one child, found {len(elem)}")
            if tag in TIMERS:
                _check_timer(where, elem, TIMERS[tag])
            else:
                _check_decorator(where, elem, DECORATORS[tag][1])
            continue
        if tag in UNSUPPORTED:
            raise UserError(f"{where}: {tag} is not supported here: {UNSUPPORTED[tag]} (docs/editing-trees.md)")
        if tag in BUILTIN_LEAVES:
            _check_attrs(where, elem, {"name"})
            if len(elem):
                raise UserError(f"{where}: {tag} is a leaf node and takes no children")
            continue
        cls = behaviours.NODES.get(tag)
        if cls is None and tag == "ChooseStrategy":
            raise UserError(f"{where}: ChooseStrategy is gone: a strategy is now a tree of its own (trees/nested_closed.xml, "
                            "nested_adaptive.xml, nested_timeaware.xml, nested_multi.xml, lawnmower.xml, oracle.xml, "
                            "moth.xml); see docs/editing-trees.md")
        if cls is None:
            hint = did_you_mean(tag, known, cutoff=0.6) or next(
                (f" (did you mean {k}?)" for k in known if k.lower() == tag.lower()), "")
            raise UserError(f"{where}: unknown node{hint}"
                            + f"; known nodes: {', '.join(known)}")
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
            problem = literal_problem(value, info)
            if problem:
                raise UserError(f"{where}: port {name}={value!r} {problem}")


def literal_problem(value: str, info: PortInformation) -> str | None:
    """Why ``value``, written in the XML, cannot be the port's value ("is not a float", "must be
    > 0"), or None."""
    try:
        ok, converted = convert_str_to_type(value, info.data_type)
    except (ValueError, TypeError):
        ok = False
    if not ok or not _simple(info.data_type):
        name = _type_name(info.data_type)
        article = "an" if name[:1] in "aeiou" else "a"
        return f"{'is empty; expected' if not value.strip() else 'is not'} {article} {name}"
    why = info.refuses(converted) if isinstance(info, BoundedPort) else None
    return f"{why} ({info.description})" if why else None


def _check_subtree(where: str, elem: ET.Element, all_ids: set[str]) -> None:
    """A ``<SubTree>``: the tree it names, no children, ``_autoremap`` true or false, every
    remapping a literal or one ``{key}``."""
    sub_id = elem.attrib.get("ID")
    if not sub_id:
        raise UserError(f"{where}: a SubTree needs the ID of the <BehaviorTree> it inserts; trees: {sorted(all_ids)}")
    if sub_id not in all_ids:
        raise UserError(f"{where}: SubTree ID {sub_id!r} names no <BehaviorTree>; trees: {sorted(all_ids)}")
    if len(elem):
        raise UserError(f"{where}: a SubTree takes no children (its nodes are in <BehaviorTree ID=\"{sub_id}\">)")
    auto = elem.attrib.get("_autoremap", "false").strip().lower()
    if auto not in ("true", "false", "1", "0"):
        raise UserError(f"{where}: _autoremap must be \"true\" or \"false\", got {elem.attrib['_autoremap']!r}")
    for attr, value in elem.attrib.items():
        if ("{" in value or "}" in value) and not _KEY.match(value):
            raise UserError(f"{where}: {attr}={value!r} is neither a value nor one blackboard key like \"{{{attr}}}\"")


def parallel_policy(where: str, elem: ET.Element) -> str:
    """The py_trees policy of a <Parallel>: BT.CPP's ``success_count`` (default -1: every child)
    and ``failure_count`` (default 1), or py_trees' ``policy``. py_trees' Parallel fails as soon
    as a child fails and succeeds when one or every child has, so only those counts are read."""
    n = len(elem)
    if "policy" in elem.attrib:
        if {"success_count", "failure_count"} & set(elem.attrib):
            raise UserError(f"{where}: give BT.CPP's success_count/failure_count or py_trees' policy, not both")
        policy = elem.attrib["policy"]
        if policy not in PARALLEL_POLICIES:
            raise UserError(f"{where}: policy={policy!r}: expected {' or '.join(PARALLEL_POLICIES)} "
                            "(or BT.CPP's success_count=\"-1\" / \"1\")")
        return policy
    counts = {}
    for key, default in (("success_count", "-1"), ("failure_count", "1")):
        value = elem.attrib.get(key, default)
        try:
            counts[key] = int(value)
        except ValueError:
            raise UserError(f"{where}: {key}={value!r} is not a whole number") from None
        if counts[key] < 0:  # BT.CPP: -1 is every child, -2 all but one, ...
            counts[key] += n + 1
    if counts["failure_count"] != 1:
        raise UserError(f"{where}: failure_count={elem.attrib['failure_count']!r}: a Parallel here fails as soon as "
                        "one child fails; write failure_count=\"1\" (or leave it out)")
    if counts["success_count"] == n:
        return "success_on_all"
    if counts["success_count"] == 1:
        return "success_on_one"
    raise UserError(f"{where}: success_count={elem.attrib['success_count']!r} of {n} children: a Parallel here "
                    "succeeds when one child has (success_count=\"1\") or every child has (\"-1\")")


def _check_decorator(where: str, elem: ET.Element, count: str | None) -> None:
    """A decorator's attributes: its count, if it takes one, a whole number >= 1 (or -1, for ever,
    for BT.CPP's RetryUntilSuccessful and Repeat)."""
    _check_attrs(where, elem, {"name"} | ({count} if count else set()))
    if count is None:
        return
    value = elem.attrib.get(count)
    forever = count != "num_failures"
    if value is None:
        raise UserError(f"{where}: {count} is not set; e.g. {count}=\"3\"" + (" (-1: for ever)" if forever else ""))
    try:
        n = int(value)
    except ValueError:
        n = 0
    if not (n >= 1 or (forever and n == -1)):
        raise UserError(f"{where}: {count}={value!r} must be a whole number >= 1" + (" or -1 (for ever)" if forever else ""))


#: the longest timer a tree may set, ms (30 days: longer than any mission the simulator may fly)
MAX_TIMER_MS = 30 * 86400 * 1000


def _check_timer(where: str, elem: ET.Element, attrs: tuple[str, ...]) -> None:
    """A timer's attributes: exactly one of ``attrs``, a whole number of ms (BT.CPP; 0 is "no
    timeout" for a Timeout and "at once" for a Delay) or py_trees' ``duration`` in seconds > 0, at
    most :data:`MAX_TIMER_MS`; a literal, since a timer reads no port."""
    _check_attrs(where, elem, {"name", *attrs})
    given = [a for a in attrs if a in elem.attrib]
    if len(given) != 1:
        names = " or ".join(attrs)
        raise UserError(f"{where}: give {names}" + (", not both" if given else f"; e.g. {attrs[0]}=\"60000\" (60 s "
                        "of mission time)"))
    key, value = given[0], elem.attrib[given[0]]
    if value.strip().startswith("{"):
        raise UserError(f"{where}: {key}={value!r}: a timer's time is a number written in the tree; it reads no "
                        "blackboard key")
    most = f"at most {MAX_TIMER_MS:.0f} ms (30 days)"
    if key == "duration":
        try:
            ok = 0 < float(value) <= MAX_TIMER_MS / 1000
        except ValueError:
            ok = False
        if not ok:
            raise UserError(f"{where}: duration={value!r} must be a number of seconds > 0 and {most}")
        return
    try:
        ok = 0 <= int(value) <= MAX_TIMER_MS
    except ValueError:
        ok = False
    if not ok:
        raise UserError(f"{where}: {key}={value!r} must be a whole number of milliseconds from 0 to {MAX_TIMER_MS:.0f} "
                        "(30 days)")


def _simple(t: object) -> bool:
    return t in (int, float, str, bool)


def _type_name(t: object) -> str:
    return getattr(t, "__name__", str(t))


def _check_attrs(where: str, elem: ET.Element, allowed: set[str]) -> None:
    for attr in elem.attrib:
        if attr not in allowed and attr not in METADATA:
            raise UserError(f"{where}: unknown attribute {attr!r}; this node takes {', '.join(sorted(allowed))}")


def load_tree(path: str | Path, mission_tree: bool | None = None) -> py_trees.behaviour.Behaviour:
    """Check and build the tree in ``path`` (its main BehaviorTree, includes resolved). Raises
    UserError. ``mission_tree``: see :func:`check_tree`."""
    path = Path(path)
    origin: Origin = {}
    root = _checked(path, mission_tree, origin)
    try:
        index = btxml.build_bt_index(root)
        main = index[root.attrib["main_tree_to_execute"]]
        table = btxml.build_subtree_remapping(main, index, {}, "/", btxml.NOOP_LOGGER)
        tree = btxml.build_tree_from_xml(main, remapping_table=table, node_registry={**behaviours.NODES, **BUILTIN_LEAVES},
                                         bt_index=index, logger=btxml.NOOP_LOGGER, subtree_namespace="/",
                                         parent_names_str="")
    except Exception as e:  # noqa: BLE001 -- the parser's own complaints, after our checks: still the user's file
        raise UserError(f"{path}: the tree could not be built: {e}") from None
    names = [n.name for n in tree.iterate()]
    if len(names) != len(set(names)):
        dup = short_name_of(next(n for n in names if names.count(n) > 1))
        at = [f"{f}:{line}" for e in root.iter() if e.attrib.get("name") == dup
              for f, line in [origin.get(id(e), (path, 0))]]
        raise UserError(f"{path}: two nodes would share the name {dup!r} ({', '.join(at) or 'in a subtree'}): "
                        "py_trees needs every node's name, with its named parents', to be its own; give one of "
                        "them, or one of their parents, another name=\"...\"")
    return tree


def short_name_of(name: str) -> str:
    """A parser node name without its parent prefix and uuid suffix."""
    return _UUID.sub("", name.rsplit(".", 1)[-1])


#: the guards of trees/safety.xml a mission tree should hold (tree check warns of a missing one)
SAFETY_GUARDS = ("VehicleEmergency", "LinkLost", "VehicleNotAccepting", "CommandsRefused", "VehicleNotFollowing",
                 "DepthEnvelopeViolated", "BatteryBelowReserve", "OutsideRegion", "MissionTimedOut", "GpsFixDue")


def lint_tree(root: py_trees.behaviour.Behaviour) -> list[str]:
    """Warnings, where the tree's shape tells, that its search can never reach an outcome."""
    kinds = {type(n).__name__ for n in root.iterate()}
    warnings = []
    localizers = {"FlyNestedLawnmower", "FlyExhaustiveLawnmower", "FlyFinalSurvey"}
    if not kinds & localizers:
        warnings.append(f"no step can localize a source (none of {', '.join(sorted(localizers))}): "
                        "the search can only end in a timeout or exhausted")
    if "FlySpiralWithProfiles" in kinds and "FlyNextDynamicLawnmower" not in kinds:
        warnings.append("FlySpiralWithProfiles queues the four dynamic lawnmowers on a detection, but no "
                        "FlyNextDynamicLawnmower flies them: no survey completes, so no maximum is ever found")
    if "FlyNextDynamicLawnmower" in kinds and "FlySpiralWithProfiles" not in kinds:
        warnings.append("FlyNextDynamicLawnmower flies the quadrants a detection queues, but no FlySpiralWithProfiles "
                        "detects the plume: no quadrant is ever queued")
    pickers = {k for k in kinds if k.startswith("Pick") and k.endswith("Maximum")}
    if "FlyNestedLawnmower" in kinds and not pickers:
        warnings.append("FlyNestedLawnmower has no Pick...Maximum step to choose its {maximum}")
    if not kinds & {"SearchFinished", "Localized", "SearchExhausted", "RobustSearchFinished"} or "ReturnToRecovery" not in kinds:
        warnings.append("no branch ends the mission when the search is finished (SearchFinished then "
                        "ReturnToRecovery): the mission runs until its timeout or hard stop")
    missing = [g for g in SAFETY_GUARDS if g not in kinds]
    if missing:
        warnings.append(f"no {', '.join(missing)} guard: nothing in the tree answers {'it' if len(missing) == 1 else 'them'} "
                        "(on a vehicle, only the mission loop's hard stop remains); trees/safety.xml's Safety "
                        "subtree holds every guard: <include path=\"safety.xml\"/> and <SubTree ID=\"Safety\" .../>")
    if not outcomes(root)[0]:
        warnings.append("the tree can never succeed (a ForceFailure, KeepRunningUntilFailure, Inverter or "
                        "AlwaysFailure decides its top): a mission ends when its tree succeeds, so this one can "
                        "only fail or run to the hard stop")
    return warnings


_D_OUTCOMES = {  # a decorator's (can succeed, can fail), from its child's
    _D.Inverter: lambda s, f: (f, s), _D.FailureIsSuccess: lambda s, f: (s or f, False),
    _D.SuccessIsFailure: lambda s, f: (False, s or f), _D.SuccessIsRunning: lambda s, f: (False, f),
    _D.FailureIsRunning: lambda s, f: (s, False), _D.RunningIsFailure: lambda s, f: (s, True),
    _D.RunningIsSuccess: lambda s, f: (True, f),
}


def outcomes(node: py_trees.behaviour.Behaviour) -> tuple[bool, bool]:
    """Whether ``node`` can ever succeed and ever fail, from the tree's shape alone (every leaf
    but AlwaysSuccess and AlwaysFailure may do either)."""
    if isinstance(node, builtin.AlwaysSuccess):
        return True, False
    if isinstance(node, builtin.AlwaysFailure):
        return False, True
    if isinstance(node, py_trees.decorators.Decorator):
        s, f = outcomes(node.decorated)
        rule = next((r for cls, r in _D_OUTCOMES.items() if type(node) is cls), None)
        return rule(s, f) if rule else (s, f)
    kids = [outcomes(c) for c in node.children]
    if not kids:
        return True, True
    every_s, any_s = all(k[0] for k in kids), any(k[0] for k in kids)
    every_f, any_f = all(k[1] for k in kids), any(k[1] for k in kids)
    if isinstance(node, py_trees.composites.Sequence):
        return every_s, any_f
    if isinstance(node, py_trees.composites.Selector):
        return any_s, every_f
    if isinstance(node, py_trees.composites.Parallel):
        one = isinstance(node.policy, py_trees.common.ParallelPolicy.SuccessOnOne)
        return (any_s if one else every_s), any_f
    return True, True


def describe_nodes() -> str:
    """Every node a tree may use, with its ports and description (for ``nestsearch tree nodes``)."""
    out = []
    for tag, cls in sorted(behaviours.NODES.items()):
        doc = inspect.getdoc(cls) or ""
        first = " ".join(doc.split("\n\n")[0].split())  # the whole first paragraph, on one line
        out.append(f"{tag}: {first}")
        for kind, ports in (("in", cls.INPUT_PORTS), ("out", cls.OUTPUT_PORTS)):
            for name, info in ports.items():
                dflt = f" = {info.default_value!r}" if info.has_default else ""
                bounds = info.range_text() if isinstance(info, BoundedPort) else ""
                bounds = f" ({bounds})" if bounds else ""
                out.append(f"    {kind:3s} {name}: {_type_name(info.data_type)}{dflt}{bounds}  {info.description}")
    return "\n".join(out)


_KEY = re.compile(r"^\{([^{}]+)\}$")
_UUID = re.compile(r"_[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$")


def short_name(node: py_trees.behaviour.Behaviour) -> str:
    """A node's own name, without the parser's parent prefix and uuid suffix."""
    return short_name_of(node.name)


def render(root: py_trees.behaviour.Behaviour, show_status: bool = False, feedback: bool = False) -> str:
    """The tree as indented text: composites with their kind and memory, leaves by name; with
    ``show_status`` each node's last status, with ``feedback`` its feedback message."""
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
        said = f"  -- {n.feedback_message}" if feedback and n.feedback_message and n.status != py_trees.common.Status.INVALID else ""
        lines.append("    " * depth + label + status + said)
        for c in n.children:
            walk(c, depth + 1)

    walk(root, 0)
    return "\n".join(lines)


def groot_model() -> str:
    """Every node as a Groot2 ``<TreeNodesModel>`` (conditions, actions, their typed ports)."""
    root = ET.Element("root", BTCPP_format="4")
    model = ET.SubElement(root, "TreeNodesModel")
    for tag, cls in sorted(behaviours.NODES.items()):
        elem = ET.SubElement(model, getattr(cls, "NODE_KIND", "Action"), ID=tag)
        for direction, ports in (("input_port", cls.INPUT_PORTS), ("output_port", cls.OUTPUT_PORTS)):
            for name, info in ports.items():
                attrs = {"name": name, "type": _type_name(info.data_type)}
                if info.has_default:
                    attrs["default"] = str(info.default_value)
                port = ET.SubElement(elem, direction, attrs)
                port.text = info.description
        doc = (inspect.getdoc(cls) or "").split("\n\n")[0].replace("\n", " ")
        ET.SubElement(elem, "MetadataFields").append(ET.Element("Metadata", description=doc))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def show_tree(path: str | Path) -> str:
    """The tree in ``path`` as indented text."""
    return render(load_tree(path))
