"""Property-based fuzzing of what users hand us: any mission file, tree file, --fault text or
mission log either loads or raises UserError -- never another exception, never a hang.

Each property starts from a valid input and mutates it (so most examples get past the first
check), or generates text from scratch. Examples are bounded (deadline per example) and few
enough that the whole file runs in well under 30 s.
"""

from __future__ import annotations

import json
import math
import tempfile
import tomllib
from pathlib import Path
from xml.sax.saxutils import quoteattr

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import behaviours
from autonomy.config import MISSION_KEYS, SAFETY_KEYS, SECTIONS, SIM_KEYS, load_mission
from autonomy.errors import UserError
from autonomy.missionlog import read_log
from autonomy.search.params import SearchParams
from autonomy.tree import COMPOSITES, load_tree
from sim.faults import KINDS, parse_fault_arg, parse_fault_table
from sim.worlds import ANALYTIC_KEYS, BLOB_KEYS, analytic_plume

ROOT = Path(__file__).resolve().parent.parent
BASE = tomllib.loads((ROOT / "trees" / "chesapeake_2019.toml").read_text())
BASE["plume"] = {"kind": "analytic", "blobs": [{"x": 800, "y": 900, "depth": 3, "peak": 80, "sigma_xy": 150,
                                                "sigma_z": 2}]}
TREE_TEXT = (ROOT / "trees" / "nested_search.xml").read_text()
KEYS = {"mission": sorted(MISSION_KEYS), "search": SearchParams.keys(), "safety": sorted(SAFETY_KEYS),
        "vehicle": sorted(SIM_KEYS), "plume": sorted(ANALYTIC_KEYS), "faults": ["events"]}
FUZZ = settings(max_examples=60, deadline=2000, suppress_health_check=[HealthCheck.too_slow], derandomize=True)

# -- values a TOML file can hold -------------------------------------------------------------
text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)
scalars = st.one_of(st.booleans(), st.integers(-10**20, 10**20).filter(lambda v: -2**63 <= v < 2**63),
                    st.floats(allow_nan=True, allow_infinity=True), text,
                    st.sampled_from([0, -1, 1, 0.5, 1e-9, 1e9, 1e300, "nested", "model", "analytic"]))
pairs = st.lists(st.floats(-1e7, 1e7) | st.just(math.nan), min_size=0, max_size=3)
values = st.one_of(scalars, pairs, st.lists(pairs, max_size=6),
                   st.dictionaries(st.sampled_from(["lat", "lon", "x", "y", "kind", "t"]) | text, scalars, max_size=3),
                   st.lists(st.dictionaries(st.sampled_from(sorted(BLOB_KEYS | {"kind", "t", "wh"})), scalars,
                                            max_size=6), max_size=3))


def toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def toml_doc(doc: dict) -> str:
    top = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    tables = [f"[{json.dumps(k)}]\n" + "\n".join(f"{json.dumps(str(key))} = {toml_value(v)}" for key, v in t.items())
              for k, t in doc.items() if isinstance(t, dict)]
    return "\n".join(top) + "\n" + "\n\n".join(tables) + "\n"


@st.composite
def mutated_missions(draw) -> dict:
    doc = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(1, 4))):
        section = draw(st.sampled_from(sorted(SECTIONS)) | text)
        table = doc.setdefault(section, {})
        if not isinstance(table, dict) or draw(st.integers(0, 20)) == 0:
            doc[section] = draw(values)  # a table that is not a table
            continue
        key = draw(st.sampled_from(KEYS.get(section, ["x"])) | text)
        if draw(st.booleans()) and key in table:
            del table[key]
        else:
            table[key] = draw(values)
    return doc


def loads_or_refuses(fn, *args):
    try:
        return fn(*args)
    except UserError as e:
        assert str(e)  # one message, never empty
        return None


# -- the mission loader ------------------------------------------------------------------------
@FUZZ
@given(doc=mutated_missions())
def test_any_mission_file_loads_or_is_refused(doc):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.toml"
        p.write_text(toml_doc(doc), encoding="utf-8")
        m = loads_or_refuses(load_mission, p)
        if m is not None:
            assert m.region is None or m.region.contains(*m.recovery)
            assert m.tick_s > 0 and m.seed >= 0


@FUZZ
@given(raw=st.binary(max_size=200) | text.map(lambda s: s.encode("utf-8")))
def test_any_bytes_as_a_mission_file_load_or_are_refused(raw):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.toml"
        p.write_bytes(raw)
        loads_or_refuses(load_mission, p)


@FUZZ
@given(section=st.dictionaries(st.sampled_from(sorted(ANALYTIC_KEYS)) | text, values, max_size=5))
def test_any_analytic_plume_table_builds_or_is_refused(section):
    section = {**BASE["plume"], **section}
    loads_or_refuses(analytic_plume, section, "m.toml: [plume]")


# -- the tree loader ---------------------------------------------------------------------------
TAGS = sorted(set(behaviours.NODES) | set(COMPOSITES)
              | {"Inverter", "KeepRunningUntilFailure", "root", "BehaviorTree", "SubTree", "include", "Bogus"})


@st.composite
def elements(draw, depth: int = 0) -> str:
    tag = draw(st.sampled_from(TAGS))
    cls = behaviours.NODES.get(tag)
    names = sorted({*getattr(cls, "INPUT_PORTS", {}), *getattr(cls, "OUTPUT_PORTS", {}), "name", "memory", "ID",
                    "path"})
    attrs = draw(st.dictionaries(st.sampled_from(names) | st.from_regex(r"[a-z_]{1,6}", fullmatch=True),
                                 st.sampled_from(["{x}", "true", "1", "-5", "nan", "nested", "warp", "", "t.xml",
                                                  "safety.xml", "../trees/safety.xml", "main"]) | text,
                                 max_size=4))
    children = draw(st.lists(elements(depth + 1), max_size=3)) if depth < 3 else []
    body = " ".join(f"{k}={quoteattr(v)}" for k, v in attrs.items())
    return f"<{tag} {body}>" + "".join(children) + f"</{tag}>"


@st.composite
def trees(draw) -> str:
    if draw(st.booleans()):  # a generated tree
        main = draw(st.sampled_from(['main_tree_to_execute="t"', "", 'main_tree_to_execute="other"']))
        return f'<root BTCPP_format="4" {main}><BehaviorTree ID="t">{draw(elements())}</BehaviorTree></root>'
    cut = draw(st.integers(0, len(TREE_TEXT)))  # the default tree, damaged at one place
    gone = draw(st.integers(0, 40))
    return TREE_TEXT[:cut] + draw(text) + TREE_TEXT[cut + gone:]


@FUZZ
@given(xml=trees())
def test_any_tree_file_loads_or_is_refused(xml):
    import py_trees

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "t.xml"
        p.write_text(xml, encoding="utf-8")
        py_trees.blackboard.Blackboard.clear()
        loads_or_refuses(load_tree, p)


# -- the fault syntax ----------------------------------------------------------------------------
numbers = st.sampled_from(["0", "10", "-5", "nan", "inf", "1e400", "3.5", "", "x", "1,2", "1,2,3"])


@FUZZ
@given(arg=st.one_of(text, st.builds(lambda k, t, d, v: f"{k}@{t}{d}{v}", st.sampled_from(KINDS) | text, numbers,
                                      st.sampled_from(["", "+"]).flatmap(lambda p: numbers.map(lambda n: p + n if p else "")),
                                      st.sampled_from(["", ":"]).flatmap(lambda p: numbers.map(lambda n: p + n if p else "")))))
def test_any_fault_text_parses_or_is_refused(arg):
    f = loads_or_refuses(parse_fault_arg, arg)
    if f is not None:
        assert f.kind in KINDS and math.isfinite(f.t) and f.t >= 0 and math.isfinite(f.duration_s)


@FUZZ
@given(entry=st.dictionaries(st.sampled_from(["kind", "t", "duration_s", "wh", "current"]) | text, values, max_size=5)
       | values)
def test_any_fault_table_parses_or_is_refused(entry):
    loads_or_refuses(parse_fault_table, entry, "m.toml: [faults] events[0]")


# -- the mission-log reader ------------------------------------------------------------------------
STATE = {"time_s": 1.0, "x": 750.0, "y": 320.0, "depth": 0.0, "heading": 0.0, "speed": 0.0, "reading": 0.1,
         "battery_wh": 579.9, "battery_capacity_wh": 580.0, "gps_fix_age_s": 1.0, "true_x": 750.0, "true_y": 320.0,
         "state_age_s": 0.0}
GOOD = [{"type": "start", "mission": "m.toml", "tree": "t.xml", "seed": 1, "t": 0.0},
        {"type": "tick", "t": 1.0, "s": STATE, "o": [1.0, 750.0, 320.0, 0.0, 0.1], "dist": 0.0},
        {"type": "event", "t": 1.0, "kind": "gps_fix", "detail": "fix"},
        {"type": "decision", "t": 1.0, "kind": "spiral", "text": "start"},
        {"type": "tick", "t": 2.0, "s": {**STATE, "time_s": 2.0}, "o": None, "dist": 1.0},
        {"type": "resume", "t": 2.0}]
json_values = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | text,
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(text, inner, max_size=3),
                           max_leaves=6)


@st.composite
def logs(draw) -> str:
    records = json.loads(json.dumps(GOOD))
    for _ in range(draw(st.integers(0, 4))):
        k = draw(st.integers(0, len(records) - 1))
        rec = records[k]
        key = draw(st.sampled_from(["type", "t", "s", "o", "dist", "kind", "detail", "mission", "seed"]))
        if draw(st.booleans()) and key in rec:
            del rec[key]
        else:
            rec[key] = draw(json_values | st.sampled_from(["tick", "event", "end", "start", "resume"]))
        if isinstance(rec.get("s"), dict) and draw(st.booleans()):
            rec["s"][draw(st.sampled_from(sorted(STATE)))] = draw(json_values)
    lines = [json.dumps(r) for r in records]
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), draw(text))  # a stray line
    out = "\n".join(lines) + "\n"
    return out[:draw(st.integers(0, len(out)))] if draw(st.booleans()) else out  # torn anywhere


@FUZZ
@given(log=logs())
def test_any_mission_log_reads_or_is_refused(log):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.jsonl"
        p.write_text(log, encoding="utf-8")
        logged = loads_or_refuses(read_log, p)
        if logged is not None:
            assert logged.last_tick is not None and logged.ticks == len(logged.samples)


@settings(max_examples=25, deadline=5000, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(log=logs())
def test_any_log_that_reads_resumes_or_is_refused(log):
    """Past the reader, the resume itself (planner replay, vehicle restore) takes what it reads."""
    import py_trees
    from conftest import analytic_mission

    from autonomy.mission import resume

    mission = analytic_mission([{"x": 800, "y": 900, "depth": 3, "peak": 80, "sigma_xy": 150, "sigma_z": 2}])
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.jsonl"
        p.write_text(log, encoding="utf-8")
        if loads_or_refuses(read_log, p) is None:
            return
        py_trees.blackboard.Blackboard.clear()
        run = loads_or_refuses(resume, mission, p)
        if run is not None:
            assert run.ticks >= 1 and math.isfinite(run.last_state.time_s)
