"""Imports run one way (docs: the README's "The pieces"): the core never reaches up.

The core -- the search, guidance, safety logic, geodesy, errors and the vehicle links -- imports
neither py_trees nor rerun, nor the behaviours, the simulator or the application shell; the
behaviours use the core only; mission files never build the simulator's world.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHELL = {"autonomy.config", "autonomy.tree", "autonomy.mission", "autonomy.missionlog", "autonomy.cli",
         "autonomy.recording", "autonomy.plot", "autonomy.benchmark", "autonomy.bench", "autonomy.samples_nc",
         "autonomy.bench_recording"}
CORE = [p for p in sorted((ROOT / "autonomy").rglob("*.py"))
        if ".".join(p.relative_to(ROOT).with_suffix("").parts) not in SHELL]


def imports(path: Path) -> set[str]:
    """Every module a file imports, at any depth (also inside functions)."""
    out: set[str] = set()
    for n in ast.walk(ast.parse(path.read_text())):
        if isinstance(n, ast.Import):
            out.update(a.name for a in n.names)
        elif isinstance(n, ast.ImportFrom) and n.module and n.level == 0:
            out.add(n.module)
            out.update(f"{n.module}.{a.name}" for a in n.names)
    return out


def reaches(mods: set[str], prefixes: set[str]) -> set[str]:
    return {m for m in mods if any(m == p or m.startswith(p + ".") for p in prefixes)}


@pytest.mark.parametrize("path", CORE, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_core_imports_nothing_above_it(path):
    bad = reaches(imports(path), {"py_trees", "rerun", "behaviours", "sim"} | SHELL)
    assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


@pytest.mark.parametrize("path", sorted((ROOT / "behaviours").glob("*.py")), ids=lambda p: p.name)
def test_behaviours_use_the_core_only(path):
    bad = reaches(imports(path), {"sim", "rerun"} | SHELL)
    assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


def test_mission_files_do_not_build_the_simulators_world():
    assert not reaches(imports(ROOT / "autonomy" / "config.py"), {"sim"})


def test_the_vehicle_links_import_no_circle():
    pkg = ROOT / "autonomy" / "vehicles"
    graph = {p.stem: {m.rsplit(".", 1)[-1] for m in reaches(imports(p), {"autonomy.vehicles"})} - {"vehicles"}
             for p in pkg.glob("*.py")}

    def cycle_from(start: str) -> bool:
        seen, stack = set(), [start]
        while stack:
            for nxt in graph.get(stack.pop(), set()) & set(graph):
                if nxt == start:
                    return True
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append(nxt)
        return False

    assert not [m for m in graph if cycle_from(m)]
