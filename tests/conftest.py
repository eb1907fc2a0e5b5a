"""Shared fixtures: the default mission and variants built from it without touching files."""

from __future__ import annotations

import dataclasses
import signal
import time
from pathlib import Path

import py_trees
import pytest

from autonomy.config import load_mission

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"


@pytest.fixture(autouse=True, scope="session")
def ctrl_c_reaches_child_processes():
    """Tests that press Ctrl-C on a ``nestsearch run`` child need it to start with SIGINT's
    default handling, as at a terminal. A shell that starts the tests in the background without
    job control (``pytest &`` in a script, nohup) ignores SIGINT, and an ignored signal stays
    ignored in every child; so the test process takes Ctrl-C back for the session."""
    before = signal.getsignal(signal.SIGINT)
    if before is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    if before is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.fixture(autouse=True)
def clean_blackboard():
    """py_trees' blackboard is class-global: clear it around every test."""
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def analytic_mission(blobs: list[dict], **changes):
    """The default mission with an analytic plume of ``blobs`` and optional field changes."""
    m = load_mission(ROOT / "trees" / "chesapeake_2019.toml")
    plume = {"kind": "analytic", "max_depth": 6.0, "blobs": blobs}
    safety = changes.pop("safety", None)
    m = dataclasses.replace(m, plume_section=plume, _plume=None, **changes)
    if safety:
        m = dataclasses.replace(m, safety=dataclasses.replace(m.safety, **safety))
    return m


def tick_until(drv, predicate, max_ticks: int = 400, period: float = 1.0, course=None):
    """Tick a vehicle link (re-sending ``course`` each tick) until ``predicate(state)``."""
    state = None
    for _ in range(max_ticks):
        state = drv.wait_for_tick(period)
        if predicate(state):
            return state
        if course is not None:
            drv.command(course)
    raise AssertionError(f"condition not met in {max_ticks} ticks; last state {state}")


def wait_wall(predicate, timeout_s: float = 5.0) -> None:
    """Wait (wall clock, bounded) until ``predicate()`` holds: tests of real-time links only."""
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError("condition not met in time")
        time.sleep(0.005)
