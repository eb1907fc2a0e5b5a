"""Shared plumbing for the behaviours: a registry of node classes and port helpers."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import py_trees
from py_trees.blackboard import Blackboard
from py_trees.ports import BehaviourWithPorts, PortInformation

from autonomy.vehicles.base import DesiredCourse
from behaviours.pytrees_speedups import DEBUG_BELOW
from behaviours.pytrees_speedups import install as _install_pytrees_speedups

_install_pytrees_speedups()  # py_trees' per-tick debug text, made cheap (same text, same decisions)

#: every node class the trees may name, by XML tag
NODES: dict[str, type[BehaviourWithPorts]] = {}

S = py_trees.common.Status


def node(cls: type[BehaviourWithPorts]) -> type[BehaviourWithPorts]:
    """Class decorator: list a behaviour under its class name (its XML tag)."""
    NODES[cls.__name__] = cls
    return cls


@dataclass(frozen=True)
class BoundedPort(PortInformation):
    """A port with the range its value must lie in: checked when a tree is loaded, for a value
    written in the XML (``limit_s="-5"``) or handed down by a ``<SubTree>``. A number must be
    finite; NaN only where ``nan_ok`` (it means "unset" there)."""

    at_least: float | None = None
    above: float | None = None
    at_most: float | None = None
    nan_ok: bool = False

    def range_text(self) -> str:
        """The range in words, e.g. ">= 0, <= 1" (empty when any finite value will do)."""
        parts = [f"{op} {v:g}" for op, v in ((">=", self.at_least), (">", self.above), ("<=", self.at_most))
                 if v is not None]
        return ", ".join(parts + (["or NaN"] if self.nan_ok else []))

    def refuses(self, value: Any) -> str | None:
        """Why ``value`` is out of range (e.g. "must be > 0"), or None when it is in range."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None
        if math.isnan(value):
            return None if self.nan_ok else "must be a number, not NaN"
        if math.isinf(value):
            return "must be finite"
        if self.at_least is not None and value < self.at_least:
            return f"must be >= {self.at_least:g}"
        if self.above is not None and not value > self.above:
            return f"must be > {self.above:g}"
        if self.at_most is not None and value > self.at_most:
            return f"must be <= {self.at_most:g}"
        return None


def port(data_type: Any, doc: str, default: Any = None, *, at_least: float | None = None,
         above: float | None = None, at_most: float | None = None, nan_ok: bool = False) -> PortInformation:
    """A required port of ``data_type`` (optional with a default); numbers within the bounds."""
    return BoundedPort(data_type=data_type, required=default is None, description=doc, default_value=default,
                       at_least=at_least, above=above, at_most=at_most, nan_ok=nan_ok)


_MISSING = object()
_RUNNING = S.RUNNING
_INVALID = S.INVALID
_IMMUTABLE = (bool, int, float, str, type(None))  # defaults that may be handed out without a copy
_STATUSES = tuple(S)  # a tuple: membership by identity, without Enum's Python-level __hash__


def settle(node: py_trees.behaviour.Behaviour, new_status: Any) -> py_trees.common.Status:
    """The end of a py_trees tick, after ``update()``: an invalid status becomes INVALID (logged),
    a node that stops running is stopped, and the status is set. Returns it."""
    if new_status not in _STATUSES:
        node.logger.error(f"A behaviour returned an invalid status, setting to INVALID [{new_status}][{node.name}]")
        new_status = _INVALID
    if new_status is not _RUNNING:
        node.stop(new_status)
    node.status = new_status
    return new_status  # type: ignore[no-any-return]


class Node(BehaviourWithPorts):
    """A behaviour whose ``update()`` only decides; ``read``/``steer`` wrap the ports.

    Port reads are on the hot path (every node, every tick, thousands of times faster than real
    time), so after the first read, which goes through py_trees' checked ``get_input``, a port
    resolves straight to its blackboard storage key.
    """

    _port_keys: dict[str, str]

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        """py_trees' leaf tick, the same steps without building a debug message nobody reads.

        Every node is ticked every tick, so py_trees' own ``Behaviour.tick`` (which formats a
        debug message and lists ``Status`` each time) was about a fifth of a simulated mission's
        wall time. Debug messages are still logged when ``py_trees.logging.level`` is ``DEBUG``.
        """
        self.tick_now()
        yield self

    def tick_now(self) -> py_trees.common.Status:
        """One tick of this leaf by a plain call (``behaviours.direct_tick``); its new status."""
        if py_trees.logging.level < DEBUG_BELOW:
            self.logger.debug(f"{self.__class__.__name__}.tick()")
        if self.status is not _RUNNING:
            self.initialise()
        return settle(self, self.update())

    def stop(self, new_status: py_trees.common.Status) -> None:
        """py_trees' leaf stop (terminate, set the status, rearm the tick), as in ``tick``."""
        if py_trees.logging.level < DEBUG_BELOW:
            self.logger.debug(f"{self.__class__.__name__}.stop({self.status}->{new_status})")
        self.terminate(new_status)
        self.status = new_status
        self.iterator = self.tick()

    def read(self, name: str) -> Any:
        keys = self.__dict__.setdefault("_port_keys", {})
        key = keys.get(name)
        if key is not None:
            value = Blackboard.storage.get(key, _MISSING)
            if value is not _MISSING:
                return value
            default = self.__dict__.get("_port_defaults", {}).get(name, _MISSING)
            if default is not _MISSING:  # nothing wired: the declared (immutable) default
                return default
        value = self.get_input(name)  # checked: type, defaults, registration
        key = self._get_blackboard_key(name)
        keys[name] = key
        if key not in Blackboard.storage and isinstance(value, _IMMUTABLE):
            self.__dict__.setdefault("_port_defaults", {})[name] = value
        return value

    def steer(self, course: DesiredCourse) -> None:
        """Write the desired course for the vehicle."""
        keys = self.__dict__.setdefault("_port_keys", {})
        key = keys.get("course")
        if key is None:
            self._set_output("course", course)
            keys["course"] = self._get_blackboard_key("course")
        else:
            Blackboard.storage[key] = course
