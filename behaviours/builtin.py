"""BehaviorTree.CPP v4 built-in nodes that a tree from Groot2 may name, as py_trees behaviours.

Only the built-ins whose meaning carries over to a tree ticked on the vehicle's clock are here;
``autonomy.tree`` refuses the others by name and says what to write instead. They are not in
:data:`behaviours.base.NODES` (``nestsearch tree nodes`` and the Groot2 palette list the
project's own nodes; Groot2 knows its built-ins already). The constructors' annotations are
types, not strings (no ``from __future__ import annotations``): py_trees' parser converts the XML
attributes by them.
"""

import py_trees

from behaviours.base import Node, S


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
