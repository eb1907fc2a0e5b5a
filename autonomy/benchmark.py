"""``nestsearch bench``: a Monte Carlo comparison of search strategies on varied worlds.

Each mission index i draws one variation of the base mission from ``seed`` (a
``numpy.random.SeedSequence`` spawned per index): the world's origin moved (the source shifted),
a start position south of the source, a time offset into the plume record, the vehicle's seed,
and sometimes a decoy patch. Every strategy flies the same variations, so the comparison is
paired, and one seed fixes the whole table. Missions run in local worker processes, or on a Dask
cluster with ``--scheduler``; each is deterministic, so both give the same rows.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from autonomy.errors import UserError, did_you_mean

TREES = Path(__file__).resolve().parent.parent / "trees"
#: strategies flown without the mission timeout and energy limit: their full cost is measured
#: (their trees carry the same safety subtree; the benchmark lifts the limits in their missions)
UNLIMITED = {"lawnmower", "oracle"}


@dataclass(frozen=True)
class Variation:
    """One mission's draw: source shift (m), start (m), time offset (s), vehicle seed, decoy."""

    index: int
    seed: int
    shift: tuple[float, float]
    start: tuple[float, float]
    time_offset_s: float
    decoy: tuple[float, float, float] | None  # x, y, peak as a fraction of the source's


#: strategy names whose tree file is named otherwise
ALIASES = {"nested": "nested_search", "robust": "robust_search"}


def strategy_tree(name: str) -> Path:
    """``trees/NAME.xml`` (``nested`` is ``nested_search.xml``, ``robust`` is ``robust_search.xml``,
    ``ablation/NAME`` a tree of ``trees/ablation/``), or a path to a user's tree."""
    p = Path(name)
    if p.suffix == ".xml":
        if not p.exists():
            raise UserError(f"--strategies: tree file {p} not found")
        return p
    f = TREES / (ALIASES.get(name, name) + ".xml")
    if not f.exists() or not _whole_tree(f):
        raise UserError(f"--strategies: unknown strategy {name!r}{did_you_mean(name, known_strategies())}; "
                        f"known: {', '.join(known_strategies())} "
                        "(or give a tree .xml)")
    return f


def _whole_tree(path: Path) -> bool:
    """Whether a tree file names a main tree to run (a subtree made to be included does not)."""
    return "main_tree_to_execute" in path.read_text(encoding="utf-8", errors="replace")


def known_strategies() -> list[str]:
    """The strategy names of the shipped trees, ``trees/`` and ``trees/ablation/``, without the
    subtrees made to be included (``safety.xml``)."""
    inverse = {v: k for k, v in ALIASES.items()}
    names = [inverse.get(t.stem, t.stem) for t in TREES.glob("*.xml") if _whole_tree(t)]
    names += [f"ablation/{t.stem}" for t in TREES.glob("ablation/*.xml") if _whole_tree(t)]
    return sorted(names)


DECOY_STRENGTH = (0.2, 0.5)  # a decoy's peak as a fraction of the source's: as strong as the world's own patches


#: ``--start-side``: how far (deg, counter-clockwise) the start's offset from the source is turned
#: from the default, south of the source; "any" draws the turn per mission
START_SIDES = {"south": 0.0, "east": 90.0, "north": 180.0, "west": 270.0, "any": None}


def draw_variations(mission: Any, n: int, seed: int, decoy_fraction: float = 0.3,
                    decoy_strength: tuple[float, float] = DECOY_STRENGTH,
                    start_side: str = "south") -> list[Variation]:
    """``n`` variations of ``mission``, the same for the same seed.

    The start lies 350-650 m from the moved source, on ``start_side`` of it (a key of
    ``START_SIDES``). Every side draws the same sources, times and decoys; only the start's
    offset is turned (for "any", by an angle drawn from its own stream)."""
    if start_side not in START_SIDES:
        raise UserError(f"--start-side: expected one of {', '.join(START_SIDES)}, got {start_side!r}")
    src = mission.true_source()
    if src is None:
        raise UserError(f"{mission.path}: the benchmark needs a world whose true source is known")
    xs = [v[0] for v in mission.region.vertices] if mission.region else [src[0] - 750, src[0] + 750]
    ys = [v[1] for v in mission.region.vertices] if mission.region else [src[1] - 750, src[1] + 750]
    out = []
    for i, ss in enumerate(np.random.SeedSequence(seed).spawn(n)):
        turn = START_SIDES[start_side]
        if turn is None:
            turn = float(np.random.default_rng(ss.spawn(1)[0]).uniform(0, 360))
        cos_t, sin_t = math.cos(math.radians(turn)), math.sin(math.radians(turn))
        rng = np.random.default_rng(ss)
        for _ in range(100):  # the moved source and the start stay well inside the region
            dx, dy = rng.uniform(-200, 200, size=2)
            sx, sy = src[0] + dx, src[1] + dy
            ox, oy = rng.uniform(-250, 250), -rng.uniform(350, 650)  # south of the source, then turned
            start = (sx + ox * cos_t - oy * sin_t, sy + ox * sin_t + oy * cos_t)
            inside = (min(xs) + 150 <= sx <= max(xs) - 150 and min(ys) + 150 <= sy <= max(ys) - 150
                      and min(xs) + 50 <= start[0] <= max(xs) - 50 and min(ys) + 50 <= start[1] <= max(ys) - 50)
            if inside and (mission.region is None or mission.region.contains(*start)):
                break
        decoy = None
        if rng.random() < decoy_fraction:
            ang = rng.uniform(0, 2 * math.pi)
            r = rng.uniform(200, 400)
            decoy = (sx + r * math.cos(ang), sy + r * math.sin(ang), float(rng.uniform(*decoy_strength)))
        out.append(Variation(i, int(rng.integers(2**31)), (float(dx), float(dy)),
                             (float(start[0]), float(start[1])), float(rng.uniform(0, 3 * 3600)), decoy))
    return out


_PLUME_CACHE: dict[str, Any] = {}


def varied_mission(mission_path: str, v: Variation, unlimited: bool) -> Any:
    """The base mission with one variation applied (the base plume is loaded once per process)."""
    from autonomy.config import load_mission
    from sim.plume import Blob, FieldWithDecoys, ShiftedField
    from sim.worlds import attach_world

    m = load_mission(mission_path)
    base = _PLUME_CACHE.get(mission_path)
    if base is None:
        base = _PLUME_CACHE[mission_path] = attach_world(m)
    else:
        m.attach_plume(base)
    assert base is not None  # a benchmark mission simulates its plume (ShiftedField needs one)
    field: Any = ShiftedField(base, v.shift[0], v.shift[1], v.time_offset_s)
    if v.decoy is not None:
        src = field.source_xy
        peak = float(np.nanmax(field.sample(0.0, src[0], src[1], np.linspace(m.search.profile_min_depth,
                                                                            m.search.profile_max_depth, 21))))
        truth = m.true_source_3d()
        depth = truth[2] if truth else m.search.profile_max_depth / 2
        # the patch tops out at its fraction of the source's peak, whatever plume lies under it,
        # so a decoy is a weaker maximum, never a stronger one
        under = float(np.nan_to_num(field.sample(0.0, v.decoy[0], v.decoy[1], depth)))
        top = max(0.0, v.decoy[2] * peak - under)
        field = FieldWithDecoys(field, [Blob(v.decoy[0], v.decoy[1], depth, top, 50.0, 1.5)])
    m = dataclasses.replace(m, seed=v.seed, start=v.start, vent_xy=None, _plume=field)
    return lift_limits(m) if unlimited else m


def lift_limits(m: Any) -> Any:
    """The mission without its timeout and energy limit (a baseline's full cost is measured);
    success within the timeout is still scored against the mission's own ``timeout_s``."""
    safety = dataclasses.replace(m.safety, max_mission_s=72 * 3600.0, timeout_s=71 * 3600.0)
    sim = dataclasses.replace(m.sim, iver2={**m.sim.iver2, "battery_capacity_wh": 1e9})
    return dataclasses.replace(m, safety=safety, sim=sim)


def _own_timeout(mission_path: Any) -> float:
    """The mission file's own timeout (s), before a baseline's limits are lifted."""
    from autonomy.config import load_mission

    return load_mission(mission_path).safety.timeout_s


def fly_one(mission_path: str, strategy: str, tree: str, v: Variation, success_radius_m: float) -> dict:
    """Fly one mission of the benchmark; a crash is a failed row with its error, never an exception."""
    from autonomy.mission import run_mission

    row: dict = {"index": v.index, "strategy": strategy, "seed": v.seed, "shift_x": round(v.shift[0], 1),
                 "shift_y": round(v.shift[1], 1), "start_x": round(v.start[0], 1), "start_y": round(v.start[1], 1),
                 "time_offset_s": round(v.time_offset_s), "decoy": v.decoy is not None}
    t0 = time.perf_counter()
    try:
        m = varied_mission(mission_path, v, strategy in UNLIMITED)
        s = run_mission(m, tree_path=tree)
    except Exception as e:  # noqa: BLE001 -- recorded as a failure; the benchmark goes on
        row.update({"outcome": "crashed", "success": False, "failure_class": "crashed",
                    "error": f"{type(e).__name__}: {e}",
                    "wall_s": round(time.perf_counter() - t0, 3)})
        return row
    decoys = [] if v.decoy is None else [(v.decoy[0], v.decoy[1])]
    row.update(score_row(s, m, success_radius_m, decoys, t0, _own_timeout(mission_path)))
    return row


def score_row(s: dict, m: Any, success_radius_m: float, decoys: list[tuple[float, float]], t0: float,
              timeout_s: float | None = None) -> dict:
    """The bench row's figures from a mission summary: success (at any true source), its failure
    class, and the costs. ``timeout_s``: the mission's own timeout, when the run lifted it."""
    hits = [d for d in s.get("true_source_scores") or []
            if d["contained"] and d["error_m"] is not None and d["error_m"] <= success_radius_m]
    success = bool(s["outcome"] == "localized" and hits)
    err = s["error_m"]
    timeout = timeout_s if timeout_s is not None else m.safety.timeout_s
    n_true = len(s.get("true_source_scores") or [])
    return {
        "outcome": s["outcome"], "success": success,
        "failure_class": failure_class(s, success, success_radius_m, decoys),
        "success_within_timeout": success and (s["search_time_s"] or math.inf) <= timeout,
        "contains_vent": s["final_survey_contains_vent"], "error_m": err,
        "distance_m": s["distance_m"], "sim_time_s": s["sim_time_s"], "search_time_s": s["search_time_s"],
        "energy_wh": s["energy_used_wh"], "timed_out": s["outcome"] == "timeout", "ticks": s["ticks"],
        "wall_s": round(time.perf_counter() - t0, 3), "error": None,
        "refined": s["refined"], "false_refined": s["false_refined"],
        "false_maxima_avoided": s["false_maxima_avoided"],
        "sources_found": s["sources_found_fraction"] if s["sources_found_fraction"] is not None
        else (len(hits) / n_true if n_true > 1 and s["outcome"] == "localized" else None),
        "true_sources": n_true,
        "detection_t": next((d["t"] for d in s["decisions"] if d["kind"] == "detection"), None),
        "candidate": [s["candidates"][0]["x"], s["candidates"][0]["y"]] if s["candidates"] else None,
        "time_by_survey_s": s.get("time_by_survey_s"),
    }


# -- world families ----------------------------------------------------------------------

_FAMILY_CACHE: dict[str, Any] = {}
_WORLD_CACHE: dict[str, Any] = {}


def _family(path: str) -> Any:
    from sim.family import load_family

    fam = _FAMILY_CACHE.get(path)
    if fam is None:
        fam = _FAMILY_CACHE[path] = load_family(path)
    return fam


def ensure_family_world(family_path: str, draw: Any) -> tuple[Path, bool]:
    """The draw's world file in the family's cache (generated when absent): (path, from cache)."""
    from sim.synth import default_cache_dir, ensure_world_file

    fam = _family(family_path)
    return ensure_world_file(draw.world(fam.path), draw.params.seed, fam.cache_dir or default_cache_dir())


def _generate(job: tuple[str, Any]) -> tuple[str, bool, float]:
    t0 = time.perf_counter()
    _, cached = ensure_family_world(*job)
    world_top(*job)
    return job[1].name, cached, time.perf_counter() - t0


def world_top(family_path: str, draw: Any) -> dict:
    """Where the draw's plume has its time-mean top over the mission (:func:`sim.plume.time_mean_top`,
    over the region, the profile depths and the timeout), cached beside the world file:
    {"x", "y", "depth", "value"}."""
    import hashlib
    import json

    from autonomy.config import load_mission
    from sim.plume import time_mean_top

    fam = _family(family_path)
    m = load_mission(fam.mission_path)
    if m.region is None:
        raise ValueError(f"{fam.mission_path}: a family's mission needs [mission] region")
    xs = [v[0] for v in m.region.vertices]
    ys = [v[1] for v in m.region.vertices]
    p = m.search
    what = (min(xs), min(ys), max(xs), max(ys), p.profile_min_depth, p.profile_max_depth, m.safety.timeout_s)
    path, _ = ensure_family_world(family_path, draw)
    cache = path.with_name(f"{path.stem}.top-{hashlib.sha1(repr(what).encode()).hexdigest()[:10]}.json")
    if cache.exists():
        return dict(json.loads(cache.read_text()))
    field, _ = family_plume(family_path, draw, m)
    x, y, z, v = time_mean_top(field, what[:4], what[4:6], what[6])
    top = {"x": round(x, 1), "y": round(y, 1), "depth": round(z, 2), "value": round(v, 2)}
    tmp = cache.with_suffix(".tmp")
    tmp.write_text(json.dumps(top))
    tmp.replace(cache)
    return top


def generate_worlds(family_path: str, draws: list, workers: int, quiet: bool = False) -> None:
    """Generate (or find in the cache) every drawn world before any mission flies, with progress."""
    import multiprocessing as mp

    t0 = time.perf_counter()
    jobs = [(family_path, d) for d in draws]
    made = 0

    def report(k: int, res: tuple[str, bool, float]) -> None:
        nonlocal made
        made += not res[1]
        if not quiet:
            print(f"\rworlds {k}/{len(jobs)}: {res[0]} {'from cache' if res[1] else f'generated in {res[2]:.1f} s'}, "
                  f"{time.perf_counter() - t0:.0f} s   ", end="", file=sys.stderr, flush=True)

    if workers <= 1 or len(jobs) == 1:
        for k, j in enumerate(jobs, 1):
            report(k, _generate(j))
    else:
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            for k, res in enumerate(pool.map(_generate, jobs), 1):
                report(k, res)
    if not quiet:
        print(f"\r{len(jobs)} worlds ready in {time.perf_counter() - t0:.0f} s ({made} generated, "
              f"{len(jobs) - made} from the cache)          ", file=sys.stderr, flush=True)


def family_plume(family_path: str, draw: Any, mission: Any) -> tuple[Any, list[tuple[float, float]]]:
    """The draw's placed field, its true sources that reach ``plume_t`` declared (vent first),
    and the list of true sources too weak to detect (left undeclared). Kept per process."""
    from sim.fvcom import Placement, plume_from_file
    from sim.plume import DeclaredSources, peak_reading

    key = f"{draw.params.cache_key(draw.params.seed)} {sorted(draw.placement.items())}"
    hit = _WORLD_CACHE.get(key)
    if hit is None:
        path, _ = ensure_family_world(family_path, draw)
        field = plume_from_file(path, "DYE", "xy", Placement.from_section(draw.placement, f"{draw.name}"),
                                (mission.frame.lat0, mission.frame.lon0))
        p = mission.search
        strong = [src for src in draw.sources[1:]
                  if peak_reading(field, src[0], src[1], (p.profile_min_depth, p.profile_max_depth),
                                  mission.safety.timeout_s) >= p.plume_t]
        weak = [src for src in draw.sources[1:] if src not in strong]
        hit = (DeclaredSources(field, [draw.vent, *strong]), weak)
        if len(_WORLD_CACHE) >= 4:
            _WORLD_CACHE.pop(next(iter(_WORLD_CACHE)))
        _WORLD_CACHE[key] = hit
    return hit


def family_mission(family_path: str, draw: Any, unlimited: bool) -> tuple[Any, list[tuple[float, float]]]:
    """The family's mission flown in the draw's world, from the draw's start, with its seed."""
    from autonomy.config import load_mission

    fam = _family(family_path)
    m = load_mission(fam.mission_path)
    field, weak = family_plume(family_path, draw, m)
    m = dataclasses.replace(m, seed=draw.vehicle_seed, start=draw.start, vent_xy=None, _plume=field)
    return (lift_limits(m) if unlimited else m), weak


def write_family_missions(family_path: str, seed: int, worlds: int, out_dir: str,
                          only: list[int] | None = None, workers: int | None = None,
                          quiet: bool = False) -> list[Path]:
    """Write, for each of the first ``worlds`` worlds of the family drawn with ``seed`` (or only
    the indices in ``only``), a mission file ``out_dir/NAME.toml`` that ``nestsearch run`` flies
    as the bench flies that world; the worlds are generated first when not cached. Returns the
    paths written."""
    from autonomy.config import load_mission
    from autonomy.errors import read_toml
    from sim.family import draw_worlds, load_family, world_mission, world_mission_text

    family = load_family(family_path)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out_dir}: is a file, expected a folder")
    picked = sorted(set(only)) if only else list(range(worlds))
    bad = [i for i in picked if i < 0 or i >= worlds]
    if bad:
        raise UserError(f"--world {bad[0]}: expected a world index from 0 to {worlds - 1} (--worlds {worlds})")
    mission = load_mission(family.mission_path)
    draws = [d for d in draw_worlds(family, mission.region, worlds, seed) if d.index in picked]
    generate_worlds(str(family.path), draws, workers or os.cpu_count() or 1, quiet)
    base = read_toml(family.mission_path, "mission")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for d in draws:
        path, _ = ensure_family_world(str(family.path), d)
        field, _ = family_plume(str(family.path), d, mission)
        sources = [(float(x), float(y)) for x, y in field.sources_xy]
        doc = world_mission(base, family.mission_path.parent, d, path, sources)
        target = out / f"{d.name}.toml"
        target.write_text(world_mission_text(doc, d, family.path, seed))
        written.append(target)
    return written


def fly_family_one(family_path: str, strategy: str, tree: str, draw: Any, success_radius_m: float) -> dict:
    """Fly one world of a family; the row names the world and every parameter drawn for it."""
    from autonomy.mission import run_mission

    row: dict = {"index": draw.index, "world": draw.name, "strategy": strategy, "seed": draw.vehicle_seed,
                 "world_key": draw.params.cache_key(draw.params.seed), "params": draw.drawn}
    t0 = time.perf_counter()
    try:
        m, weak = family_mission(family_path, draw, strategy in UNLIMITED)
        row["undetectable_sources"] = [[round(x, 1), round(y, 1)] for x, y in weak]
        top = world_top(family_path, draw)
        truths = list(getattr(m._plume, "sources_xy", None) or [draw.vent])
        offset = min(math.hypot(top["x"] - x, top["y"] - y) for x, y in truths)
        row.update({"field_top": [top["x"], top["y"]], "field_top_offset_m": round(offset, 1),
                    "source_at_top": offset <= success_radius_m})
        s = run_mission(m, tree_path=tree)
    except Exception as e:  # noqa: BLE001 -- recorded as a failure; the benchmark goes on
        row.update({"outcome": "crashed", "success": False, "failure_class": "crashed",
                    "error": f"{type(e).__name__}: {e}", "wall_s": round(time.perf_counter() - t0, 3)})
        return row
    row.update(score_row(s, m, success_radius_m, [(x, y) for x, y, _ in draw.decoys], t0,
                         _own_timeout(_family(family_path).mission_path)))
    return row


#: failure classes, in the order they are tested (defined in docs/benchmark.md)
FAILURE_CLASSES = ("success", "crashed", "timeout before detection", "never detected", "timeout with candidate",
                   "timeout before a candidate", "aborted", "decoy localized", "vent outside final block",
                   "off the vent in the final block", "edge maximum", "plume patch localized")


def failure_class(s: dict, success: bool, radius_m: float, decoys: list[tuple[float, float]]) -> str:
    """The rule or situation that failed a mission, from its summary (see docs/benchmark.md)."""
    if success:
        return "success"
    detected = any(d["kind"] == "detection" for d in s["decisions"])
    outcome = s["outcome"]
    if not detected and outcome != "localized":  # (the lawnmower and oracle localize without one)
        return "timeout before detection" if outcome == "timeout" else "never detected"
    if outcome == "timeout":
        return "timeout with candidate" if s.get("refined") else "timeout before a candidate"
    if outcome != "localized" or not s["candidates"]:
        return "aborted"
    best = s["candidates"][0]
    scores = s.get("true_source_scores") or []
    near = min((d["error_m"] for d in scores if d["error_m"] is not None), default=math.inf)
    decoy = min((math.hypot(best["x"] - x, best["y"] - y) for x, y in decoys), default=math.inf)
    block = s.get("final_block") or {}
    side = block.get("side") or 3 * radius_m
    if decoy < near and decoy <= side:
        return "decoy localized"
    if near <= side:
        return "off the vent in the final block" if any(d["contained"] for d in scores) else "vent outside final block"
    if block and _chain_open(s.get("refined_bins") or [], block):
        return "edge maximum"
    return "plume patch localized"


def _chain_open(refined: list[dict], block: dict) -> bool:
    """Whether a refined bin whose nested 3 x 3 block holds the final block's centre had an
    unsampled neighbour at the end (it won as a maximum against neighbours never flown)."""
    cx, cy = block["x0"] + block["side"] / 2, block["y0"] + block["side"] / 2
    return any(abs(cx - r["x"]) <= 1.5 * r["spacing"] and abs(cy - r["y"]) <= 1.5 * r["spacing"]
               and r["unsampled_neighbours"] for r in refined)


def _pct(values: list[float | None], q: float) -> float | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return round(float(np.percentile(vals, q)), 2) if vals else None


#: the kinds of survey a mission's time is split into (the summary's ``time_by_survey_s``), in
#: the order a search flies them
SURVEY_KINDS = ("spiral", "profile", "dynamic_lawnmower", "contour_closing", "nested", "final_survey",
                "transit", "lawnmower", "return")


def _survey_kinds(by_kind: list[dict]) -> list[str]:
    """The survey kinds named in ``by_kind`` (dicts keyed by kind): known ones in
    :data:`SURVEY_KINDS` order, then any others sorted."""
    named = {k for d in by_kind for k in d}
    return [k for k in SURVEY_KINDS if k in named] + sorted(named - set(SURVEY_KINDS))


def success_interval(successes: int, missions: int) -> list[float] | None:
    """The 95 % Wilson score interval ``[low, high]`` of a success rate of ``successes`` in
    ``missions`` (None without missions): how far the rate could move on another sample of worlds."""
    if missions <= 0:
        return None
    from scipy.stats import binomtest  # scipy.stats takes a moment to import; only the bench needs it

    ci = binomtest(successes, missions).proportion_ci(confidence_level=0.95, method="wilson")
    return [round(float(ci.low), 4), round(float(ci.high), 4)]


def aggregate(rows: list[dict], strategies: list[str]) -> dict:
    """Figures per strategy and the ratios against the baselines."""
    out: dict = {}
    for name in strategies:
        rs = [r for r in rows if r["strategy"] == name]
        ok = [r for r in rs if r.get("outcome") != "crashed"]
        wins = sum(bool(r["success"]) for r in rs)
        fig: dict[str, Any] = {
            "missions": len(rs), "success_rate": round(wins / max(1, len(rs)), 4),
            "success_ci95": success_interval(wins, len(rs)),
            "success_within_timeout_rate": round(sum(bool(r.get("success_within_timeout")) for r in rs) / max(1, len(rs)), 4),
            "timeouts": sum(bool(r.get("timed_out")) for r in rs), "crashed": len(rs) - len(ok)}
        for key, label in (("error_m", "error_m"), ("distance_m", "distance_m"), ("sim_time_s", "sim_time_s"),
                           ("energy_wh", "energy_wh")):
            vals = [r.get(key) for r in ok]
            fig[f"median_{label}"] = _pct(vals, 50)
            fig[f"p90_{label}"] = _pct(vals, 90)
        for key in ("false_refined", "sources_found"):
            vals = [r.get(key) for r in ok if r.get(key) is not None]
            fig[f"mean_{key}"] = round(float(np.mean(cast("list[float]", vals))), 3) if vals else None  # Nones dropped
        timed = [r["time_by_survey_s"] for r in ok if r.get("time_by_survey_s")]
        kinds = _survey_kinds(timed)
        fig["mean_time_by_survey_h"] = {k: round(sum(tb.get(k, 0.0) for tb in timed) / len(timed) / 3600, 3)
                                        for k in kinds} if timed else {}
        at_top = [r for r in rs if r.get("source_at_top") is True]
        elsewhere = [r for r in rs if r.get("source_at_top") is False]
        if at_top or elsewhere:  # a family: how the strategy does where a maximum search can succeed
            fig["worlds_source_at_top"] = len(at_top)
            fig["success_rate_source_at_top"] = round(sum(r["success"] for r in at_top) / len(at_top), 4) if at_top else None
            fig["success_rate_top_elsewhere"] = (round(sum(r["success"] for r in elsewhere) / len(elsewhere), 4)
                                                 if elsewhere else None)
        out[name] = fig
    ratios: dict = {}
    if "nested" in out:
        for base in ("oracle", "lawnmower"):
            if base in out:
                for key in ("distance_m", "sim_time_s"):
                    a, b = out["nested"][f"median_{key}"], out[base][f"median_{key}"]
                    ratios[f"nested/{base} {key}"] = round(a / b, 3) if a and b else None
        for name in ("robust", "robust_trail_head"):  # the check: no more than 1.5x the paper's distance
            if name in out:
                a, b = out[name]["median_distance_m"], out["nested"]["median_distance_m"]
                ratios[f"{name}/nested distance_m"] = round(a / b, 3) if a and b else None
    return {"strategies": out, "ratios": ratios}


#: drawn world parameters the bench splits its success by (``params`` keys of a family row), and
#: derived ones: how many decoys, and how far (deg, 0-180) the start's bearing from the vent lies
#: from the mean current's direction -- 0: the start sits down-current, in the vent's trail
SPLIT_PARAMETERS = ("radius_m", "diffusivity_m2_s", "mean_current_m_s", "tide_m_s", "meander_m_s", "pulsing",
                    "start_distance_m", "start_off_trail_deg", "layer_depth_m", "tilt_m_per_km", "decoys")


def _split_value(params: dict, key: str) -> float | None:
    """A row's value of one split parameter (None: not drawn in this row)."""
    if key == "decoys":
        return float(len(params["decoys"])) if isinstance(params.get("decoys"), list) else None
    if key == "start_off_trail_deg":
        b, c = params.get("start_bearing_deg"), params.get("mean_current_toward_deg")
        if b is None or c is None:
            return None
        return abs((float(b) - float(c) + 180.0) % 360.0 - 180.0)
    v = params.get(key)
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def success_by_parameter(rows: list[dict], strategies: list[str], parts: int = 3) -> dict:
    """Each strategy's success in the worlds split by one drawn parameter at a time: into ``parts``
    equal-count ranges of its value over the worlds (the same split for every strategy), or by
    value where it is a count of at most four values (decoys) or takes fewer values than ``parts``. ``{parameter: [{"range": [lo, hi],
    "worlds": n, "success_rate": {strategy: rate}}, ...]}``; empty without family rows."""
    values: dict[str, dict[int, float]] = {}
    for r in rows:
        if not isinstance(r.get("params"), dict):
            continue
        for key in SPLIT_PARAMETERS:
            v = _split_value(r["params"], key)
            if v is not None:
                values.setdefault(key, {})[r["index"]] = v
    out: dict = {}
    for key, by_world in values.items():
        vals = np.array(list(by_world.values()))
        uniq = np.unique(vals)
        if len(uniq) < parts or (len(uniq) <= 4 and np.all(uniq == np.round(uniq))):
            edges = [(float(u), float(u)) for u in uniq]  # a count (decoys), or too few worlds: by value
        else:
            cuts = np.quantile(vals, np.linspace(0.0, 1.0, parts + 1))
            edges = [(float(cuts[i]), float(cuts[i + 1])) for i in range(parts)]
        groups = []
        for i, (lo, hi) in enumerate(edges):
            last = i == len(edges) - 1
            worlds = {w for w, v in by_world.items() if lo <= v and (v <= hi if last or lo == hi else v < hi)}
            if not worlds:
                continue
            rate = {}
            for name in strategies:
                rs = [r for r in rows if r["strategy"] == name and r["index"] in worlds]
                rate[name] = round(sum(bool(r["success"]) for r in rs) / len(rs), 4) if rs else None
            groups.append({"range": [round(lo, 4), round(hi, 4)], "worlds": len(worlds), "success_rate": rate})
        out[key] = groups
    return out


def format_by_parameter(result: dict) -> str:
    """:func:`success_by_parameter`'s figures as a Markdown table ("" when there are none)."""
    split = result.get("success_by_parameter") or {}
    if not split:
        return ""
    names = list(result["strategies"])
    lines = ["| drawn parameter | range | worlds | " + " | ".join(names) + " |", "|---|---|---|" + "---|" * len(names)]
    for key, groups in split.items():
        for g in groups:
            lo, hi = g["range"]
            span = f"{lo:.3g}" if lo == hi else f"{lo:.3g} - {hi:.3g}"
            cells = ["-" if g["success_rate"].get(n) is None else f"{g['success_rate'][n]:.0%}" for n in names]
            lines.append(f"| {key} | {span} | {g['worlds']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: a strategy's wall time relative to the nested search's, before any of its missions has finished
#: (measured on the demo world: the lawnmower flies ~20 h in ~4x the nested search's wall time, the
#: oracle and the moth under 1 h)
STRATEGY_COST = {"lawnmower": 4.0, "oracle": 0.35, "moth": 0.4}


class Progress:
    """A one-line progress bar on stderr; the ETA weights each waiting mission by its strategy's
    cost: the mean wall time of that strategy's finished missions, or, before one has finished,
    :data:`STRATEGY_COST` scaled by the strategies seen so far."""

    def __init__(self, strategies: list[str], what: str = "missions") -> None:
        self.total, self.done, self.t0, self.what = len(strategies), 0, time.perf_counter(), what
        self.waiting: dict[str, int] = {}
        for name in strategies:
            self.waiting[name] = self.waiting.get(name, 0) + 1
        self.walls: dict[str, list[float]] = {}

    def cost(self, name: str) -> float:
        """Expected wall time (s) of one mission of ``name``."""
        seen = {k: sum(v) / len(v) for k, v in self.walls.items() if v}
        if name in seen:
            return seen[name]
        if not seen:
            return STRATEGY_COST.get(name, 1.0)
        unit = sum(w / STRATEGY_COST.get(k, 1.0) for k, w in seen.items()) / len(seen)
        return STRATEGY_COST.get(name, 1.0) * unit

    def eta(self) -> float:
        """Seconds left: elapsed x (expected cost left / expected cost done)."""
        el = time.perf_counter() - self.t0
        done = sum(self.cost(k) * len(v) for k, v in self.walls.items())
        left = sum(self.cost(k) * n for k, n in self.waiting.items())
        return el * left / done if done > 0 else 0.0

    def step(self, row: dict) -> None:
        self.done += 1
        name = row["strategy"]
        self.waiting[name] = max(0, self.waiting.get(name, 0) - 1)
        self.walls.setdefault(name, []).append(float(row.get("wall_s") or 0.0))
        el = time.perf_counter() - self.t0
        bar = "#" * int(30 * self.done / self.total)
        where = f"{row['strategy']} {row.get('world', '#' + str(row['index']))}"
        print(f"\r[{bar:<30}] {self.done}/{self.total} {self.what}, {el:.0f} s, eta {self.eta():.0f} s "
              f"({where}: {row.get('outcome')})   ", end="", file=sys.stderr, flush=True)
        if self.done == self.total:
            print(file=sys.stderr)


def run_local(jobs: list[tuple], workers: int, on_row: Callable[[dict], None],
              fn: Callable[..., dict] | None = None) -> list[dict]:
    """Missions (``fn(*job)``, default :func:`fly_one`) in local worker processes (forked, so the
    loaded plume is shared)."""
    import multiprocessing as mp

    fn = fn or fly_one
    rows = []
    if workers <= 1:
        for j in jobs:
            rows.append(fn(*j))
            on_row(rows[-1])
        return rows
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        futures = [pool.submit(fn, *j) for j in jobs]
        for f in as_completed(futures):
            rows.append(f.result())
            on_row(rows[-1])
    except BaseException:  # Ctrl-C: the missions not yet flown are dropped, the workers stopped
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return rows


def connect_scheduler(address: str) -> Any:
    """A Dask client for ``tcp://HOST:PORT``; UserError when it cannot be reached."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise UserError("--scheduler needs dask.distributed: pip install 'nestsearch[cluster]'") from None
    try:
        return Client(address, timeout="5s")
    except (OSError, TimeoutError, ValueError) as e:
        raise UserError(f"--scheduler {address}: cannot reach the Dask scheduler ({e})") from None


def run_dask(client: Any, jobs: list[tuple], on_row: Callable[[dict], None],
             fn: Callable[..., dict] | None = None) -> list[dict]:
    """The same missions on a Dask cluster (a worker without the world in its cache generates it)."""
    from dask.distributed import as_completed as dask_completed

    futures = [client.submit(one_at_a_time, fn or fly_one, *j, pure=False) for j in jobs]
    rows = []
    try:
        for f in dask_completed(futures):
            try:
                rows.append(f.result())
            except Exception as e:  # noqa: BLE001 - a worker that died (KilledWorker), a lost scheduler
                raise UserError(f"--scheduler: a mission could not be flown on the cluster ({type(e).__name__}: "
                                f"{str(e)[:300]}); the {len(rows)} flown so far are kept. Start the workers "
                                "with one thread each: dask worker ADDRESS --nthreads 1 --nworkers N") from None
            on_row(rows[-1])
    except BaseException:
        client.cancel(futures)
        raise
    return rows


#: one mission at a time in each process: the netCDF/HDF5 library a plume is read through is not
#: thread-safe, and a Dask worker runs its tasks in threads (with two, every mission segfaulted)
_ONE_MISSION = threading.Lock()


def one_at_a_time(fn: Callable[..., dict], *job: Any) -> dict:
    """``fn(*job)`` holding this process's mission lock (for Dask's worker threads)."""
    with _ONE_MISSION:
        return fn(*job)


def format_table(result: dict) -> str:
    """The figures per strategy as a Markdown table, ratios below."""
    head = ("| strategy | missions | success | 95 % interval | success in 3.5 h | median error m | p90 error m | median distance km "
            "| p90 distance km | median time h | p90 time h | median energy Wh | timeouts | crashed |")
    lines = [head, "|" + "---|" * 14]
    for name, f in result["strategies"].items():
        def km(v): return "-" if v is None else f"{v / 1000:.1f}"
        def h(v): return "-" if v is None else f"{v / 3600:.2f}"
        def m(v): return "-" if v is None else f"{v:.1f}"
        ci = f.get("success_ci95")
        span = "-" if not ci else f"{ci[0]:.0%}-{ci[1]:.0%}"
        lines.append(f"| {name} | {f['missions']} | {f['success_rate']:.0%} | {span} | {f['success_within_timeout_rate']:.0%} | "
                     f"{m(f['median_error_m'])} | {m(f['p90_error_m'])} | {km(f['median_distance_m'])} | "
                     f"{km(f['p90_distance_m'])} | {h(f['median_sim_time_s'])} | {h(f['p90_sim_time_s'])} | "
                     f"{m(f['median_energy_wh'])} | {f['timeouts']} | {f['crashed']} |")
    multi = {n: f["mean_sources_found"] for n, f in result["strategies"].items() if f.get("mean_sources_found") is not None}
    if multi:
        lines.append("")
        lines.append("mean fraction of the true sources found: " + ", ".join(f"{n} {v:.0%}" for n, v in multi.items()))
    tops = {n: f for n, f in result["strategies"].items() if "worlds_source_at_top" in f}
    if tops:
        f0 = next(iter(tops.values()))
        def pc(v): return "-" if v is None else f"{v:.0%}"
        lines.append("")
        lines.append(f"a true source lies at the plume's time-mean top in {f0['worlds_source_at_top']} of "
                     f"{f0['missions']} worlds; success there / elsewhere: "
                     + ", ".join(f"{n} {pc(f['success_rate_source_at_top'])} / {pc(f['success_rate_top_elsewhere'])}"
                                 for n, f in tops.items()))
    if result["ratios"]:
        lines.append("")
        lines.append("ratios of medians: " + ", ".join(f"{k} = {v}" for k, v in result["ratios"].items()))
    return "\n".join(lines)


def format_time_by_survey(result: dict) -> str:
    """Mean hours per mission spent in each kind of survey, per strategy (Markdown), with each
    kind's share of the mission."""
    figs = {n: f.get("mean_time_by_survey_h") or {} for n, f in result["strategies"].items()}
    kinds = _survey_kinds(list(figs.values()))
    if not kinds:
        return ""
    lines = ["| mean h per mission | " + " | ".join(figs) + " |", "|---|" + "---|" * len(figs)]
    totals = [sum(v.values()) for v in figs.values()]
    for k in kinds:
        cells = [f"{v.get(k, 0.0):.2f} ({v.get(k, 0.0) / total:.0%})" if total > 0 else "-"
                 for v, total in zip(figs.values(), totals, strict=True)]
        lines.append(f"| {k.replace('_', ' ')} | " + " | ".join(cells) + " |")
    lines.append("| total | " + " | ".join(f"{total:.2f}" for total in totals) + " |")
    return "\n".join(lines)


def format_failures(result: dict) -> str:
    """Missions per failure class and strategy, as a Markdown table (classes that occurred)."""
    fc = result.get("failure_classes") or {}
    names = list(fc)
    seen = [c for c in FAILURE_CLASSES if any(fc[n].get(c) for n in names)]
    lines = ["| failure class | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for c in seen:
        lines.append(f"| {c} | " + " | ".join(str(fc[n].get(c, 0)) for n in names) + " |")
    return "\n".join(lines)


def bench(mission_path: str | None, strategies: list[str], missions: int, seed: int, json_path: str | None,
          csv_path: str | None, plot_path: str | None, scheduler: str | None, workers: int | None,
          success_radius_m: float | None = None, decoy_fraction: float = 0.3, quiet: bool = False,
          decoy_strength: tuple[float, float] = DECOY_STRENGTH, family_path: str | None = None,
          worlds: int | None = None, start_side: str | None = None) -> dict:
    """Run the benchmark and write what was asked for; returns the JSON-shaped result.

    With ``family_path`` (a family file) the missions are ``worlds`` drawn worlds of the family,
    each generated and cached before any mission flies; otherwise ``missions`` variations of one
    mission's world.
    """
    from autonomy.config import DEFAULT_MISSION, load_mission

    family = None
    if family_path is not None:
        from sim.family import draw_worlds, load_family

        if mission_path is not None:
            raise UserError("--family and --mission: give one (a family names its own mission)")
        if start_side is not None:
            raise UserError("--family and --start-side: a family draws its own start bearings "
                            "(start_bearing_deg in the family file); --start-side is for one world")
        family = load_family(family_path)
        mission_path = str(family.mission_path)
    elif missions < 1:
        raise UserError(f"--missions must be at least 1, got {missions}")
    side = start_side or "south"
    mission_path = str(mission_path or DEFAULT_MISSION)
    mission = load_mission(mission_path)   # a world that fails to load fails here, before any mission
    from sim.faults import parse_fault_table

    for n, entry in enumerate(mission.faults):  # as the vehicle will read them: refused now, not 'crashed' later
        parse_fault_table(entry, f"{mission_path}: [faults] events[{n}]")
    if family is None:
        from sim.worlds import attach_world

        attach_world(mission)
    trees = {s: str(strategy_tree(s)) for s in strategies}
    from autonomy.tree import check_tree

    for tree in trees.values():  # a tree's mistake is the user's: say so, not 'crashed' in every mission
        check_tree(Path(tree), mission_tree=True)
    for path in (json_path, csv_path, plot_path):
        if path and not Path(path).resolve().parent.exists():
            raise UserError(f"{path}: folder does not exist")
    radius = success_radius_m or 2 * mission.search.final_spacing
    if not 0 <= decoy_fraction <= 1:
        raise UserError(f"--decoys must be a fraction between 0 and 1, got {decoy_fraction}")
    if not 0 <= decoy_strength[0] <= decoy_strength[1] < 1:
        raise UserError(f"--decoy-strength needs 0 <= LO <= HI < 1 (fractions of the vent's strength: a decoy "
                        f"as strong as the vent is a second source), got {decoy_strength}")
    n_workers = workers or os.cpu_count() or 1
    # the client is closed however the run ends: a bench called from a long Python session
    # (a notebook, the tests) would otherwise keep its IO loop threads and connection alive
    client = connect_scheduler(scheduler) if scheduler else None
    try:
        if family is not None:
            draws = draw_worlds(family, mission.region, worlds if worlds is not None else missions, seed)
            generate_worlds(str(family.path), draws, n_workers if client is None else 1, quiet)
            jobs: list[tuple] = [(str(family.path), s, trees[s], d, radius) for d in draws for s in strategies]
            fn: Callable[..., dict] = fly_family_one
        else:
            variations = draw_variations(mission, missions, seed, decoy_fraction, decoy_strength, side)
            # variation-major, so the strategies finish together and the ETA sees every one early
            jobs = [(mission_path, s, trees[s], v, radius) for v in variations for s in strategies]
            fn = fly_one
        progress = Progress([j[1] for j in jobs]) if not quiet else None
        show = progress.step if progress else (lambda row: None)
        rows: list[dict] = []

        def on_row(row: dict) -> None:
            rows.append(row)
            show(row)

        t0 = time.perf_counter()
        stopped: BaseException | None = None
        try:
            if client is not None:
                run_dask(client, jobs, on_row, fn)
            else:
                run_local(jobs, n_workers, on_row, fn)
        except (KeyboardInterrupt, UserError) as e:  # Ctrl-C, a cluster that failed: keep what flew
            if not rows:
                raise
            stopped = e
        wall = max(time.perf_counter() - t0, 1e-3)
    finally:
        if client is not None:
            client.close()
    if stopped is not None:
        print(f"\nnestsearch: bench stopped after {len(rows)} of {len(jobs)} missions; the tables and files "
              "below hold those", file=sys.stderr)
    rows.sort(key=lambda r: (strategies.index(r["strategy"]), r["index"]))
    result = aggregate(rows, strategies)
    result["failure_classes"] = {name: {c: n for c in FAILURE_CLASSES
                                        if (n := sum(r.get("failure_class") == c for r in rows
                                                     if r["strategy"] == name))}
                                 for name in strategies}
    per = len(jobs) // max(1, len(strategies)) if stopped is None else \
        min(sum(r["strategy"] == n for r in rows) for n in strategies)
    if stopped is not None:
        result["stopped"] = f"after {len(rows)} of {len(jobs)} missions ({type(stopped).__name__})"
    result.update({"mission": mission_path, "seed": seed, "missions_per_strategy": per,
                   "success_radius_m": radius, "wall_time_s": round(wall, 1),
                   "missions_per_minute": round(len(rows) / wall * 60, 1)})
    if family is not None:
        result.update({"family": str(family.path), "worlds": per,
                       "success_by_parameter": success_by_parameter(rows, strategies)})
    else:
        result.update({"decoy_fraction": decoy_fraction, "decoy_strength": list(decoy_strength),
                       "start_side": side})
    result["missions"] = rows
    if not quiet:
        print(format_table(result))
        print()
        print(format_failures(result))
        if by_survey := format_time_by_survey(result):
            print()
            print("where the time goes (mean hours per mission, by survey flown; the way home is `return`):")
            print(by_survey)
        if result.get("success_by_parameter"):
            print()
            print("success by drawn parameter (the worlds split into equal thirds of each value; a count, or a "
                  "value over fewer than three worlds, by value):")
            print(format_by_parameter(result))
        print(f"{len(rows)} missions in {wall:.0f} s ({result['missions_per_minute']:.0f} missions/min)")
    if json_path:
        Path(json_path).write_text(json.dumps(result, indent=2))
    if csv_path:
        keys = sorted({k for r in rows for k in r})
        with open(csv_path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows([{k: json.dumps(v) if isinstance(v, (dict, list)) else v for k, v in r.items()}
                         for r in rows])
    if plot_path:
        plot_bench(result, plot_path)
    if stopped is not None:
        raise stopped  # (the CLI's exit status: 130 for Ctrl-C, 2 for a cluster that failed)
    return result


def plot_bench(result: dict, path: str) -> None:
    """Box plots of distance, time and error per strategy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result["strategies"])
    rows = result["missions"]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    for ax, (key, label, scale) in zip(axes, (("distance_m", "distance flown (km)", 1e-3),
                                              ("sim_time_s", "mission time (h)", 1 / 3600),
                                              ("error_m", "localization error (m)", 1.0))):
        data = [[r[key] * scale for r in rows if r["strategy"] == n and r.get(key) is not None] for n in names]
        ax.boxplot(data, tick_labels=names, showfliers=True)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].axhline(3.5, color="tab:red", lw=1, ls="--", label="3.5 h timeout")
    axes[1].legend(loc="upper left", fontsize=8)
    fig.suptitle(f"nestsearch bench: {result['missions_per_strategy']} missions per strategy, seed {result['seed']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

