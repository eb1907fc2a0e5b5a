"""Make py_trees' switched-off debug logging cheaper: same text, same decisions.

py_trees 2.6 builds a debug message on every tick and stop of every node, whatever its logging
level: ``self.logger.debug(f"...{self.status}->{new_status}")``. Two pieces of that are slow on
CPython 3.11 (together about 8 % of a simulated mission's wall time, measured side by side):

- formatting a ``Status`` member (``Enum.__format__`` calls ``Enum.__str__``, both in Python);
- the level test inside ``Logger.debug``, ``level < Level.INFO``, which reads an ``IntEnum`` member
  through the class's descriptor on every call.

:func:`install` replaces both with equivalents. ``format(status)`` and ``str(status)`` still give
``"Status.SUCCESS"`` (the text is precomputed from ``Enum.__str__`` itself), and debug messages are
still printed when ``py_trees.logging.level`` is ``DEBUG``. Nothing a tree decides depends on it.
"""

from __future__ import annotations

import enum

import py_trees
from py_trees import console
from py_trees import logging as pt_logging

#: py_trees prints debug text while its logging level is below this (its INFO), as a plain int
DEBUG_BELOW = int(pt_logging.Level.INFO)

_installed = False


def install() -> None:
    """Install the faster status text and debug-level test into py_trees (idempotent)."""
    global _installed
    if _installed:
        return
    status = py_trees.common.Status
    for member in status:  # on the member itself: a dict keyed by members would hash them in Python
        member._text = enum.Enum.__str__(member)  # type: ignore[attr-defined]

    def status_str(self: py_trees.common.Status) -> str:
        return self._text  # type: ignore[attr-defined,no-any-return]

    def status_format(self: py_trees.common.Status, spec: str) -> str:
        return self._text if not spec else format(self._text, spec)  # type: ignore[attr-defined,no-any-return]

    def debug(self: pt_logging.Logger, msg: str) -> None:
        if pt_logging.level < DEBUG_BELOW:
            console.logdebug(self.prefix + msg)

    status.__str__ = status_str  # type: ignore[method-assign,assignment]
    status.__format__ = status_format  # type: ignore[method-assign,assignment]
    pt_logging.Logger.debug = debug  # type: ignore[method-assign]
    _installed = True
