"""``tick_tree`` ticks a tree as py_trees' generators do: the same statuses, hooks and order.

Random trees of Sequences and Selectors (with and without memory), decorators and scripted leaves
are built twice from one seed; one copy is ticked with py_trees' ``tick_once``, the other with
``tick_tree``, and every node's status and every hook call are compared tick by tick.
"""

from __future__ import annotations

import random

import py_trees
import pytest

from behaviours.base import Node
from behaviours.direct_tick import tick_tree

S = py_trees.common.Status
LEAF_STATUSES = (S.SUCCESS, S.FAILURE, S.RUNNING)


class RandomLeaf(Node):
    """A leaf whose statuses come from a seeded stream; every hook call goes into ``log``."""

    INPUT_PORTS: dict[str, object] = {}
    OUTPUT_PORTS: dict[str, object] = {}

    def __init__(self, name: str, seed: int, log: list[str]) -> None:
        super().__init__(name=name)
        self.rng = random.Random(seed)
        self.log = log

    def initialise(self) -> None:
        self.log.append(f"{self.name}.initialise")

    def update(self) -> S:
        status = self.rng.choice(LEAF_STATUSES)
        self.log.append(f"{self.name}.update->{status.name}")
        return status

    def terminate(self, new_status: S) -> None:
        self.log.append(f"{self.name}.terminate({new_status.name})")


def build(rng: random.Random, log: list[str], depth: int = 0, counter: list[int] | None = None) -> py_trees.behaviour.Behaviour:
    """A random tree: a composite at the root, leaves below, a decorator now and then."""
    counter = [0] if counter is None else counter
    counter[0] += 1
    name = f"n{counter[0]}"
    kind = rng.random()
    if depth >= 3 or (depth > 0 and kind < 0.35):
        return RandomLeaf(name, rng.randrange(1 << 30), log)
    if 0 < depth and kind < 0.45:
        child = build(rng, log, depth + 1, counter)
        decorator = rng.choice([py_trees.decorators.SuccessIsRunning, py_trees.decorators.Inverter,
                                py_trees.decorators.FailureIsRunning])
        return decorator(name=name, child=child)
    composite = rng.choice([py_trees.composites.Sequence, py_trees.composites.Selector])
    children = [build(rng, log, depth + 1, counter) for _ in range(rng.randint(2 if depth == 0 else 0, 4))]
    return composite(name=name, memory=rng.random() < 0.4, children=children)


def snapshot(root: py_trees.behaviour.Behaviour) -> list[tuple[str, str, str | None]]:
    return [(n.name, n.status.name, getattr(getattr(n, "current_child", None), "name", None))
            for n in root.iterate()]


@pytest.mark.parametrize("seed", range(60))
def test_random_trees_tick_the_same_as_py_trees_generators(seed: int) -> None:
    log_gen: list[str] = []
    log_direct: list[str] = []
    by_generator = build(random.Random(seed), log_gen)
    direct = build(random.Random(seed), log_direct)
    for tick in range(40):
        by_generator.tick_once()
        status = tick_tree(direct)
        assert status is direct.status
        assert snapshot(direct) == snapshot(by_generator), f"tree {seed}, tick {tick}"
        assert log_direct == log_gen, f"tree {seed}, tick {tick}"


def test_the_random_trees_exercise_their_leaves() -> None:
    """The comparison above is not vacuous: most random trees tick leaves, and they change."""
    busy = 0
    for seed in range(60):
        log: list[str] = []
        root = build(random.Random(seed), log)
        for _ in range(40):
            tick_tree(root)
        busy += any(".terminate(INVALID)" in line for line in log) and any("->RUNNING" in line for line in log)
    assert busy >= 30


def test_a_node_kind_it_does_not_know_goes_through_its_generator() -> None:
    log: list[str] = []
    leaves = [RandomLeaf(f"leaf{i}", i, log) for i in range(3)]
    parallel = py_trees.composites.Parallel(name="p", policy=py_trees.common.ParallelPolicy.SuccessOnAll(),
                                            children=leaves)
    root = py_trees.composites.Sequence(name="root", memory=False, children=[parallel])
    tick_tree(root)
    assert all(leaf.status is not S.INVALID for leaf in leaves)
    assert parallel.status is not S.INVALID


def test_a_new_selector_choice_stops_the_running_child_of_lower_priority() -> None:
    log: list[str] = []
    high, low = RandomLeaf("high", 0, log), RandomLeaf("low", 0, log)
    high.update = lambda: S.FAILURE  # type: ignore[method-assign]
    low.update = lambda: S.RUNNING  # type: ignore[method-assign]
    root = py_trees.composites.Selector(name="root", memory=False, children=[high, low])
    tick_tree(root)
    assert low.status is S.RUNNING
    high.update = lambda: S.RUNNING  # type: ignore[method-assign]
    tick_tree(root)
    assert high.status is S.RUNNING and low.status is S.INVALID
    assert log[-1] == "low.terminate(INVALID)"


def test_at_debug_level_the_tree_goes_through_py_trees_and_logs(capsys: pytest.CaptureFixture[str]) -> None:
    log: list[str] = []
    root = py_trees.composites.Sequence(name="root", memory=False, children=[RandomLeaf("leaf", 1, log)])
    level = py_trees.logging.level
    py_trees.logging.level = py_trees.logging.Level.DEBUG
    try:
        tick_tree(root)
    finally:
        py_trees.logging.level = level
    assert "Sequence.tick()" in capsys.readouterr().out


def test_a_leaf_with_its_own_tick_is_ticked_through_it() -> None:
    class OwnTick(RandomLeaf):
        def tick(self):  # type: ignore[no-untyped-def]
            self.log.append("own tick")
            yield from super().tick()

    log: list[str] = []
    root = py_trees.composites.Sequence(name="root", memory=False, children=[OwnTick("leaf", 3, log)])
    tick_tree(root)
    assert log[0] == "own tick" and root.children[0].status is not S.INVALID
