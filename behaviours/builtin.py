"""BehaviorTree.CPP v4 built-in nodes that a tree from Groot2 may name, as py_trees behaviours.

Only the built-ins whose meaning carries over to a tree ticked on the vehicle's clock are here;
``autonomy.tree`` refuses the others by name and says what to write instead. They are not in
:data:`behaviours.base.NODES` (``nestsearch tree nodes`` and the Groot2 palette list the
project's own nodes; Groot2 knows its built-ins already). The constructors' annotations are
types, not strings (no ``from __future__ import annotations``): py_trees' parser converts the XML
attributes by them.
"""

import math
from collections.abc import Iterator

import py_trees
from py_trees.blackboard import Blackboard

from behaviours.base import Node, S, settle


class AlwaysSuccess(Node):
    """BT.CPP's AlwaysSuccess: SUCCESS at once."""

    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}

    def update(self) -> S:
        return S.SUCCESS


class AlwaysFailure(Node):
    """BT.CPP's AlwaysFailure: FAILURE at once."""

    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}

    def update(self) -> S:
        return S.FAILURE


class RetryUntilSuccessful(py_trees.decorators.Retry):
    """BT.CPP's RetryUntilSuccessful: a child that fails is tried again, ``num_attempts`` times in
    all (-1: for ever); SUCCESS as soon as it succeeds, FAILURE after the last failed attempt.

    BT.CPP tries again within the same tick; here the next attempt is the next tick (so a child
    that fails at once cannot spin the tick loop), and the decorator is RUNNING in between.
    """

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, num_attempts: int):
        super().__init__(name=name, child=child, num_failures=int(num_attempts))

    def update(self) -> S:
        if self.num_failures == -1 and self.decorated.status == S.FAILURE:
            self.failures += 1
            self.feedback_message = f"attempt {self.failures} failed; trying again (no limit)"
            return S.RUNNING
        return super().update()


class Repeat(py_trees.decorators.Repeat):
    """BT.CPP's Repeat: the child is run again each time it succeeds, ``num_cycles`` successes in
    all (-1: for ever); FAILURE as soon as it fails.

    BT.CPP starts the next cycle within the same tick; here it starts on the next tick, and the
    decorator is RUNNING in between.
    """

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, num_cycles: int):
        super().__init__(name=name, child=child, num_success=int(num_cycles))


#: where the mission loop puts the state it read from the vehicle each tick (autonomy.mission.tick)
VEHICLE_STATE_KEY = "/vehicle_state"


def mission_time_s() -> float:
    """The vehicle's clock (s): the time of the state the mission loop read this tick. BT.CPP's
    timers count the system clock; here they count this one, so a timer means the same at 50x in
    simulation as on the water."""
    state = Blackboard.storage.get(VEHICLE_STATE_KEY)
    if state is None:
        raise RuntimeError(f"a timer was ticked with no {VEHICLE_STATE_KEY} on the blackboard: "
                           "trees run through the mission loop (autonomy.mission), which writes it each tick")
    return float(state.time_s)


def _duration_s(what: str, msec: int | None, duration: float | None) -> float:
    if (msec is None) == (duration is None):
        raise ValueError(f"{what} takes msec (BT.CPP, ms) or duration (py_trees, s), one of them")
    return msec / 1000.0 if msec is not None else float(duration or 0.0)


class Timeout(py_trees.decorators.Decorator):
    """BT.CPP's Timeout on the vehicle's clock: the child runs as usual, but once it has been
    RUNNING for ``msec`` ms of mission time (or py_trees' ``duration``, s) it is halted and the
    decorator FAILS, without ticking the child again (BT.CPP's timer halts it between ticks).
    ``msec="0"`` never times out, as in BT.CPP. The clock starts when the decorator starts; a
    branch preempted by a higher priority (a GPS fix, say) starts its timeout again when it
    resumes, as BT.CPP's halt does.
    """

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, msec: int | None = None,
                 duration: float | None = None):
        super().__init__(name=name, child=child)
        self.duration_s = _duration_s("Timeout", msec, duration)
        self.deadline_s = math.inf

    def initialise(self) -> None:
        self.deadline_s = mission_time_s() + self.duration_s if self.duration_s > 0 else math.inf
        self.feedback_message = ""

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != S.RUNNING:
            self.initialise()
        elif mission_time_s() >= self.deadline_s:
            self.feedback_message = f"timed out after {self.duration_s:g} s of mission time"
            settle(self, S.FAILURE)  # halts the running child
            yield self
            return
        yield from self.decorated.tick()
        child = self.decorated.status
        if child == S.RUNNING:
            left = self.deadline_s - mission_time_s()
            self.feedback_message = f"{left:.0f} s left" if math.isfinite(left) else "no time limit"
        settle(self, self.update())
        yield self

    def update(self) -> S:
        """The child's status (the deadline is checked before the child is ticked)."""
        return self.decorated.status


class Delay(py_trees.decorators.Decorator):
    """BT.CPP's Delay on the vehicle's clock: RUNNING for ``delay_msec`` ms of mission time
    without ticking the child, then the child's status. When the child ends (or the decorator is
    halted) the next start waits again."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, delay_msec: int):
        super().__init__(name=name, child=child)
        self.delay_s = int(delay_msec) / 1000.0
        self.until_s = -math.inf

    def initialise(self) -> None:
        self.until_s = mission_time_s() + self.delay_s
        self.feedback_message = ""

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != S.RUNNING:
            self.initialise()
        left = self.until_s - mission_time_s()
        if left > 0:
            self.feedback_message = f"waiting {left:.0f} s more"
            self.status = S.RUNNING
            yield self
            return
        yield from self.decorated.tick()
        self.feedback_message = ""
        settle(self, self.update())
        yield self

    def update(self) -> S:
        """The child's status, once the wait is over."""
        return self.decorated.status
