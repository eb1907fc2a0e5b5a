"""Shared plumbing for the behaviours: a registry of node classes and port helpers."""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.blackboard import Blackboard
from py_trees.ports import BehaviourWithPorts, PortInformation

from autonomy.vehicles.base import DesiredCourse

#: every node class the trees may name, by XML tag
NODES: dict[str, type[BehaviourWithPorts]] = {}

S = py_trees.common.Status


def node(cls: type[BehaviourWithPorts]) -> type[BehaviourWithPorts]:
    """Class decorator: list a behaviour under its class name (its XML tag)."""
    NODES[cls.__name__] = cls
    return cls


def port(data_type: Any, doc: str, default: Any = None) -> PortInformation:
    """A required port of ``data_type`` (optional with a default)."""
    if default is None:
        return PortInformation(data_type=data_type, required=True, description=doc)
    return PortInformation(data_type=data_type, default_value=default, required=False, description=doc)


_MISSING = object()


class Node(BehaviourWithPorts):
    """A behaviour whose ``update()`` only decides; ``read``/``steer`` wrap the ports.

    Port reads are on the hot path (every node, every tick, thousands of times faster than real
    time), so after the first read, which goes through py_trees' checked ``get_input``, a port
    resolves straight to its blackboard storage key.
    """

    _port_keys: dict[str, str]

    def read(self, name: str) -> Any:
        keys = self.__dict__.setdefault("_port_keys", {})
        key = keys.get(name)
        if key is not None:
            value = Blackboard.storage.get(key, _MISSING)
            if value is not _MISSING:
                return value
        value = self.get_input(name)  # checked: type, defaults, registration
        key = self._get_blackboard_key(name)
        if key in Blackboard.storage:
            keys[name] = key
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
