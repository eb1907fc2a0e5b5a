"""Tick a whole tree by plain calls instead of py_trees' nested generators.

py_trees ticks a tree through generators: each composite re-yields every node ticked below it,
so a leaf at depth d costs d generator resumptions, every tick, for every node. The mission loop
never looks at what is yielded (it reads statuses afterwards, as ``Behaviour.tick_once`` does),
so :func:`tick_tree` takes the same steps with calls that return each node's new status:

- a ``Sequence`` ticks its children in order until one does not succeed; when it was not already
  running it first resets every child it holds, and without memory it stops the children after
  the one that stopped it;
- a ``Selector`` ticks its children in order until one runs or succeeds; when that child differs
  from the one chosen before it stops every child of lower priority;
- a decorator ticks its child, then decides from its own ``update``;
- a :class:`behaviours.base.Node` leaf runs ``tick_now``.

Every other kind of node (a ``Parallel``, a user's own composite) is ticked through its own
generator, so any tree still runs. With ``py_trees.logging.level`` at DEBUG the whole tree goes
through py_trees' generators, so its debug messages come out as they always did.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.composites import Selector, Sequence
from py_trees.decorators import Decorator

from behaviours.base import Node, S, settle
from behaviours.pytrees_speedups import DEBUG_BELOW

_RUNNING, _SUCCESS, _FAILURE, _INVALID = S.RUNNING, S.SUCCESS, S.FAILURE, S.INVALID

Step = Callable[[Any], S]  # each takes the node kind _step_for chose it for


def tick_tree(root: Behaviour) -> S:
    """Tick ``root`` once, as ``root.tick_once()`` would; return its new status."""
    if py_trees.logging.level < DEBUG_BELOW:
        root.tick_once()
        return root.status
    return _tick(root)


def _tick(node: Behaviour) -> S:
    step = _STEPS.get(type(node))
    if step is None:
        step = _STEPS[type(node)] = _step_for(type(node))
    return step(node)


def _step_for(cls: type) -> Step:
    """The direct step for a class whose ``tick`` is one this module knows, else its generator."""
    tick = getattr(cls, "tick", None)
    if tick is Node.tick:
        return _tick_leaf
    if tick is Sequence.tick:
        return _tick_sequence
    if tick is Selector.tick:
        return _tick_selector
    if tick is Decorator.tick:
        return _tick_decorator
    return _tick_by_generator


_STEPS: dict[type, Step] = {}


def _tick_by_generator(node: Behaviour) -> S:
    for _ in node.tick():
        pass
    return node.status


def _tick_leaf(node: Node) -> S:
    return node.tick_now()


def _tick_sequence(seq: Sequence) -> S:
    children = seq.children
    index = 0
    if seq.status is not _RUNNING:
        seq.current_child = children[0] if children else None
        for child in children:
            if child.status is not _INVALID:
                child.stop(_INVALID)
        seq.initialise()
    elif seq.memory and seq.current_child is not None:
        index = children.index(seq.current_child)
    else:
        seq.current_child = children[0] if children else None
    if not children:
        seq.current_child = None
        seq.stop(_SUCCESS)
        return seq.status
    last = len(children) - 1
    while True:
        status = _tick(children[index])
        if status is not _SUCCESS:
            if not seq.memory:
                for later in children[index + 1:]:
                    if later.status is not _INVALID:
                        later.stop(_INVALID)
            if status is _RUNNING:
                seq.status = status
            else:
                seq.stop(status)
            return seq.status
        if index == last:
            break
        index += 1
        seq.current_child = children[index]
    seq.stop(_SUCCESS)
    return seq.status


def _tick_selector(sel: Selector) -> S:
    children = sel.children
    if sel.status is not _RUNNING:
        sel.current_child = children[0] if children else None
        sel.initialise()
    if not children:
        sel.current_child = None
        sel.stop(_FAILURE)
        return sel.status
    index = 0
    if sel.memory:
        assert sel.current_child is not None  # set above whenever it was not running
        index = children.index(sel.current_child)
        for earlier in children[:index]:
            if earlier.status is not _INVALID:
                earlier.stop(_INVALID)
    previous = sel.current_child
    for child in children[index:]:
        status = _tick(child)
        if status is _RUNNING or status is _SUCCESS:
            sel.current_child = child
            if previous is not child:  # a new choice: everything of lower priority stops
                for lower in children[children.index(child) + 1:]:
                    if lower.status is not _INVALID:
                        lower.stop(_INVALID)
            if status is _SUCCESS:
                sel.stop(status)
            else:
                sel.status = status
            return sel.status
    sel.stop(_FAILURE)
    sel.current_child = children[-1]
    return sel.status


def _tick_decorator(dec: Decorator) -> S:
    if dec.status is not _RUNNING:
        dec.initialise()
    _tick(dec.decorated)
    return settle(dec, dec.update())
