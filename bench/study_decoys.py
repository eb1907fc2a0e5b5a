"""Study: in the missions where a tree localized a decoy, what had it seen of the vent, and how
much time had it left? (docs/robust-search-log.md, "The robust tree's failures, read closely".)

    nestsearch bench --family trees/world_family.toml --worlds 200 --seed 2 --strategies robust --json s2.json
    python bench/study_decoys.py s2.json [--strategy robust] [--out DIR]

Takes the rows of ``--strategy`` whose failure class is "decoy localized" from a family bench's
JSON, writes each world's mission (as ``nestsearch family`` does), flies it again with the same
tree and seed (``nestsearch run --samples``; the rows are deterministic, so it flies as the bench
flew it), and reads its readings at the survey depth (within 0.5 m) on the mission's coarse bin
grid (``spacing0``):

- ``left_h``: hours left before the timeout when the mission ended;
- ``vent_bin``: the strongest reading in the vent's coarse bin, ``-`` if the vehicle never took
  one there;
- ``open_edge``: how many bins (the larger of the column and row steps) the nearest *open* bin lies
  from the vent's: a bin that read at least ``plume_t`` with a neighbour never sampled, where the
  plume goes on beyond the map;
- ``near``: the strongest reading within half a coarse bin of the reported source;
- ``far`` and ``far_to_vent_m``: the strongest reading more than a coarse bin from it, and how far
  that reading lay from the nearest true source.

Prints a row per mission and a summary. Missions and samples are kept in ``--out`` (default
``~/.cache/nestsearch/study_decoys/``). Progress on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DECOY = "decoy localized"


def map_figures(xy: np.ndarray, values: np.ndarray, estimate: tuple[float, float], sources: list[tuple[float, float]],
                bin_m: float, origin: tuple[float, float], plume_t: float) -> dict:
    """The study's figures from readings ``values`` at ``xy`` (n, 2; m) taken at the survey depth,
    the reported source ``estimate``, the true ``sources`` (the vent first) and the coarse grid."""
    cells = np.floor((xy - np.asarray(origin)) / bin_m).astype(int)
    strongest: dict[tuple[int, int], float] = {}
    for (i, j), v in zip(map(tuple, cells), values):
        strongest[(int(i), int(j))] = max(strongest.get((int(i), int(j)), -math.inf), float(v))
    vent = (int(math.floor((sources[0][0] - origin[0]) / bin_m)), int(math.floor((sources[0][1] - origin[1]) / bin_m)))
    steps = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)]
    open_bins = [k for k, v in strongest.items() if v >= plume_t
                 and any((k[0] + di, k[1] + dj) not in strongest for di, dj in steps)]
    to_estimate = np.hypot(xy[:, 0] - estimate[0], xy[:, 1] - estimate[1])
    near, far = to_estimate <= bin_m / 2, to_estimate > bin_m
    i_far = int(np.argmax(np.where(far, values, -np.inf))) if far.any() else None
    far_to_vent = None if i_far is None else min(math.hypot(xy[i_far, 0] - x, xy[i_far, 1] - y) for x, y in sources)
    return {"vent_bin": strongest.get(vent),
            "open_edge": min((max(abs(k[0] - vent[0]), abs(k[1] - vent[1])) for k in open_bins), default=None),
            "near": float(values[near].max()) if near.any() else None,
            "far": None if i_far is None else float(values[i_far]), "far_to_vent_m": far_to_vent}


def fly(job: tuple[str, str, str]) -> dict:
    """Fly one written mission with ``--samples`` and ``--summary``; its figures (map_figures + left_h)."""
    import netCDF4

    from autonomy.config import load_mission

    mission_path, tree, out = job
    stem = Path(mission_path).stem
    samples, summary = Path(out) / f"{stem}.nc", Path(out) / f"{stem}.json"
    subprocess.run([sys.executable, "-m", "autonomy.cli", "run", mission_path, "--tree", tree, "--samples",
                    str(samples), "--summary", str(summary)], check=True, capture_output=True, cwd=ROOT)
    s = json.loads(summary.read_text())
    m = load_mission(mission_path)
    with netCDF4.Dataset(samples) as d:
        x, y, z, v = (np.asarray(d[k][:], dtype=float) for k in ("x", "y", "depth", "plume"))
    keep = np.isfinite(v) & (np.abs(z - s["survey_depth_m"]) <= 0.5)
    c = s["candidates"][0]
    figures = map_figures(np.column_stack([x[keep], y[keep]]), v[keep], (c["x"], c["y"]),
                          [(p["x"], p["y"]) for p in s["true_sources"]], m.search.spacing0, m.search.grid_origin,
                          m.search.plume_t)
    return {"world": stem, "left_h": (m.safety.timeout_s - s["sim_time_s"]) / 3600, **figures}


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="a family bench's JSON (nestsearch bench --family ... --json)")
    ap.add_argument("--strategy", default="robust", help="the strategy whose decoy failures are read (robust)")
    ap.add_argument("--out", default=str(Path.home() / ".cache" / "nestsearch" / "study_decoys"))
    args = ap.parse_args(argv)
    from autonomy.benchmark import strategy_tree, write_family_missions

    data = json.loads(Path(args.run).read_text())
    if "family" not in data:
        sys.exit(f"{args.run}: not a family bench (no 'family'): run nestsearch bench --family ... --json")
    rows = [r for r in data["missions"] if r["strategy"] == args.strategy and r.get("failure_class") == DECOY]
    if not rows:
        print(f"{args.run}: no {DECOY!r} rows of {args.strategy}")
        return 0
    out = Path(args.out) / f"seed{data['seed']}"
    paths = write_family_missions(data["family"], int(data["seed"]), int(data["worlds"]), str(out),
                                  [int(r["index"]) for r in rows], quiet=True)
    tree = str(strategy_tree(args.strategy))
    results = []
    with ProcessPoolExecutor(os.cpu_count() or 1) as pool:
        for n, r in enumerate(pool.map(fly, [(str(p), tree, str(out)) for p in paths]), 1):
            print(f"\rflown {n}/{len(paths)}", end="", file=sys.stderr, flush=True)
            results.append(r)
    print(file=sys.stderr)
    print(f"{'world':<28}{'left_h':>7}{'vent_bin':>9}{'open_edge':>10}{'near':>7}{'far':>7}{'far_to_vent_m':>14}")
    for r in results:
        print(f"{r['world']:<28}{r['left_h']:>7.2f}{_fmt(r['vent_bin'], '.0f'):>9}{_fmt(r['open_edge'], 'd'):>10}"
              f"{_fmt(r['near'], '.0f'):>7}{_fmt(r['far'], '.0f'):>7}{_fmt(r['far_to_vent_m'], '.0f'):>14}")
    n = len(results)
    seen = [r for r in results if r["vent_bin"] is not None]
    unseen = [r for r in results if r["vent_bin"] is None]
    passed = [r for r in results if r["far_to_vent_m"] is not None and r["far_to_vent_m"] <= 50]
    print(f"\n{n} decoy failures of {args.strategy}: {sum(r['left_h'] >= 1 for r in results)} ended 1 h or more "
          f"before the timeout (median {np.median([r['left_h'] for r in results]):.2f} h left)")
    print(f"  the vent's coarse bin sampled in {len(seen)}; its strongest reading there: "
          + ", ".join(f"{r['vent_bin']:.0f}" for r in sorted(seen, key=lambda r: r["vent_bin"])))
    print(f"  the strongest reading over a bin from the reported source lay within 50 m of a true source in "
          f"{len(passed)}; the reported source's neighbourhood read higher in "
          f"{sum((r['near'] or 0) > (r['far'] or 0) for r in passed)} of them")
    print(f"  any reading over a bin from the reported source beat those near it in "
          f"{sum((r['far'] or -1) > (r['near'] or math.inf) for r in results)} of {n}")
    opened = [r["open_edge"] for r in unseen]
    print(f"  the vent's bin never sampled in {len(unseen)}; the map's nearest open bin lay from it: "
          + ", ".join(f"{k} bin(s) in {opened.count(k)}" for k in sorted({o for o in opened if o is not None}))
          + (f", none open in {opened.count(None)}" if None in opened else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
