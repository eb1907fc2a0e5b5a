"""The faster leaf tick and status text behave as py_trees' own: same statuses, hooks and text."""

from __future__ import annotations

import py_trees
import pytest

from behaviours.base import Node, port

S = py_trees.common.Status


class Scripted(Node):
    """A leaf that returns the statuses it is given, one per tick, and counts its hooks."""

    INPUT_PORTS: dict[str, object] = {}
    OUTPUT_PORTS: dict[str, object] = {}

    def __init__(self, statuses: list[object]) -> None:
        super().__init__(name="scripted")
        self.statuses = list(statuses)
        self.initialised = 0
        self.terminated: list[S] = []

    def initialise(self) -> None:
        self.initialised += 1

    def update(self) -> S:
        return self.statuses.pop(0)  # type: ignore[return-value]

    def terminate(self, new_status: S) -> None:
        self.terminated.append(new_status)


def test_status_text_is_the_enum_text() -> None:
    assert str(S.SUCCESS) == "Status.SUCCESS"
    assert f"{S.RUNNING}" == "Status.RUNNING"
    assert f"[{S.FAILURE:>16}]" == "[  Status.FAILURE]"
    assert f"{S.INVALID!r}" == repr(S.INVALID)


def test_a_leaf_initialises_once_per_run_and_terminates_when_it_ends() -> None:
    leaf = Scripted([S.RUNNING, S.RUNNING, S.SUCCESS, S.FAILURE])
    for _ in range(3):
        leaf.tick_once()
    assert leaf.status is S.SUCCESS
    assert leaf.initialised == 1 and leaf.terminated == [S.SUCCESS]
    leaf.tick_once()  # not running any more: initialised again
    assert leaf.status is S.FAILURE
    assert leaf.initialised == 2 and leaf.terminated == [S.SUCCESS, S.FAILURE]


def test_an_invalid_status_from_update_becomes_invalid() -> None:
    leaf = Scripted(["done"])
    leaf.tick_once()
    assert leaf.status is S.INVALID and leaf.terminated == [S.INVALID]


def test_a_running_leaf_preempted_by_its_parent_terminates_invalid() -> None:
    leaf = Scripted([S.RUNNING])
    guard = py_trees.behaviours.StatusQueue(name="guard", queue=[S.FAILURE], eventually=S.SUCCESS)
    root = py_trees.composites.Selector(name="root", memory=False, children=[guard, leaf])
    root.tick_once()
    assert leaf.status is S.RUNNING
    root.tick_once()  # the guard now succeeds: the running leaf is preempted
    assert leaf.status is S.INVALID and leaf.terminated == [S.INVALID]


@pytest.mark.parametrize("level, logged", [(py_trees.logging.Level.DEBUG, True),
                                           (py_trees.logging.Level.INFO, False)])
def test_debug_messages_are_logged_only_at_debug_level(monkeypatch: pytest.MonkeyPatch,
                                                       level: py_trees.logging.Level,
                                                       logged: bool) -> None:
    lines: list[str] = []
    monkeypatch.setattr(py_trees.console, "logdebug", lines.append)
    monkeypatch.setattr(py_trees.logging, "level", level)
    Scripted([S.SUCCESS]).tick_once()
    if logged:
        assert any("Scripted.tick()" in line for line in lines)
        assert any("Scripted.stop(Status.INVALID->Status.SUCCESS)" in line for line in lines)
    else:
        assert lines == []


class Reader(Node):
    """A leaf with one port that has a default: it reads it once per tick."""

    INPUT_PORTS = {"depth": port(float, "m", default=2.5)}
    OUTPUT_PORTS: dict[str, object] = {}

    def __init__(self) -> None:
        super().__init__(name="reader")
        self.seen: list[float] = []

    def update(self) -> S:
        self.seen.append(self.read("depth"))
        return S.SUCCESS


def test_an_unwired_port_reads_its_default_until_a_value_is_written() -> None:
    py_trees.blackboard.Blackboard.clear()
    leaf = Reader()
    leaf.setup_ports(port_remappings={"depth": "/test_reader_depth"})
    leaf.tick_once()
    leaf.tick_once()  # the shortcut: the default, without py_trees' checked read
    py_trees.blackboard.Blackboard.storage["/test_reader_depth"] = 4.0
    leaf.tick_once()
    assert leaf.seen == [2.5, 2.5, 4.0]
