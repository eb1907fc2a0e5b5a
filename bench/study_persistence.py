"""Study: would repeated passes over the final survey, read for where the plume *persists*, place
the source better than the robust tree's top estimate of one pass? (docs/robust-search-log.md,
"Tried and dropped"; the answer so far is no.)

    python bench/study_persistence.py [--seed 1] [--worlds 40]
    python bench/study_persistence.py --particle 1        # the cached particle worlds of seed 1

Flies the robust tree in each world (the family's, trees/world_family.toml, or the particle
worlds that ``bench/particle_worlds.py --seed S`` built and cached), then takes the readings of
its reported source's final survey blocks at the survey depth and re-reads the true field at the
same places and depths one and two survey durations later (plus two minutes), with the mission's
sensor noise: the passes a vehicle would fly if it flew the block again on the same lines. Each
reading is then scored by how far its source estimate lies from the nearest true source:

- ``one pass``: the tree's top estimate (:func:`autonomy.search.state.estimate_from_top`);
- ``two (three) passes pooled``: the same estimate over the readings of both (all three) passes;
- ``min of N passes``: each final bin (a ninth of the block's side) read by the lowest of its
  per-pass mean readings -- high only where the plume stayed -- then the top estimate over the
  bin centres (and, ``best bin``, the single highest of them);
- ``mean of N passes``: the same with the mean of the per-pass means;
- ``time-mean``: the field's mean over the mission (every 10 min) at the readings' places, the
  limit of many passes;
- ``revisit 4 spots``: the four strongest final bins of the one pass (at least two bins apart)
  flown through in turn for 30 min, one a minute, the source placed at the spot whose mean reading
  is highest; ``best of the 4 spots``: the nearest of them, the most any choice among them gets.

Prints a row per world and the successes (within 50 m) of each reading, with those gained and lost
against one pass. Progress on stderr.
"""

from __future__ import annotations

import argparse
import glob
import math
import os
import sys
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FAMILY = str(ROOT / "trees" / "world_family.toml")
READINGS = ("one pass", "two passes pooled", "three passes pooled", "min of 2 passes", "min of 2, best bin", "min of 3 passes",
            "mean of 3 passes", "time-mean", "revisit 4 spots, 30 min", "best of the 4 spots")


def bin_means(points: np.ndarray, values: np.ndarray, sw: tuple[float, float], side_m: float) -> dict:
    """Mean reading of each bin ``side_m`` wide from ``sw`` (m) that holds at least two readings,
    keyed (column, row)."""
    cells = np.floor((points - np.asarray(sw)) / side_m).astype(int)
    sums: dict[tuple[int, int], list[float]] = {}
    for (i, j), v in zip(map(tuple, cells), values):
        sums.setdefault((int(i), int(j)), []).append(float(v))
    return {k: float(np.mean(v)) for k, v in sums.items() if len(v) >= 2}


def persistent_bins(passes: list[np.ndarray], points: np.ndarray, sw: tuple[float, float], side_m: float,
                    combine: Callable[[list[float]], float] = min) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres (n, 2) m, reading) of the bins read on every pass, each read by ``combine`` of
    its per-pass means: ``min`` is high only where the plume stayed through every pass."""
    maps = [bin_means(points, v, sw, side_m) for v in passes]
    keys = sorted(set.intersection(*(set(m) for m in maps)))
    centres = np.asarray([(sw[0] + (i + 0.5) * side_m, sw[1] + (j + 0.5) * side_m) for i, j in keys], dtype=float)
    return centres.reshape(-1, 2), np.asarray([combine([m[k] for m in maps]) for k in keys], dtype=float)


def distinct_top_bins(means: dict, sw: tuple[float, float], side_m: float, k: int = 4,
                      apart_bins: float = 2.0) -> list[tuple[float, float]]:
    """Centres (m) of the ``k`` strongest bins of ``means`` ((column, row) -> mean), strongest
    first, each at least ``apart_bins`` bins from those picked before it."""
    picked: list[tuple[int, int]] = []
    for key in sorted(means, key=lambda q: -means[q]):
        if all(math.dist(key, q) >= apart_bins for q in picked):
            picked.append(key)
        if len(picked) == k:
            break
    return [(sw[0] + (i + 0.5) * side_m, sw[1] + (j + 0.5) * side_m) for i, j in picked]


def revisit(field, spots: list[tuple[float, float]], depth: float, t0: float, window_s: float, hop_s: float,
            noise: float, rng: np.random.Generator, pass_m: float = 16.0) -> np.ndarray:
    """Mean reading at each spot when the vehicle circles through them for ``window_s`` from
    ``t0``, one spot every ``hop_s``, each visit a ``pass_m`` line through it read at 5 points."""
    sums, counts = np.zeros(len(spots)), np.zeros(len(spots))
    offsets = np.linspace(-pass_m / 2, pass_m / 2, 5)
    for n, t in enumerate(np.arange(t0, t0 + window_s, hop_s)):
        i = n % len(spots)
        x, y = spots[i][0] + offsets, np.full(5, spots[i][1])
        v = np.asarray(field.sample(np.full(5, t), x, y, np.full(5, depth)), dtype=float)
        v = v + noise * rng.standard_normal(5)
        ok = np.isfinite(v)
        sums[i] += v[ok].sum()
        counts[i] += ok.sum()
    return np.where(counts > 0, sums / np.maximum(counts, 1), -np.inf)


def _open(world: str | int, seed: int, worlds: int):
    """The mission of a family world (its index) or of a particle world (its mission file)."""
    from autonomy.config import load_mission

    if isinstance(world, str):
        from sim.worlds import attach_world

        m = load_mission(world)
        attach_world(m)
        return m, Path(world).stem
    from autonomy.benchmark import _family, family_mission
    from sim.family import draw_worlds

    fam = _family(FAMILY)
    draw = draw_worlds(fam, load_mission(fam.mission_path).region, worlds, seed)[world]
    return family_mission(FAMILY, draw, False)[0], draw.name


def study_one(job: tuple[str | int, int, int]) -> dict:
    """Fly the robust tree in one world and score each reading of its final survey (m from the
    nearest true source; absent when nothing was localized in a block)."""
    world, seed, worlds = job
    sys.path.insert(0, str(ROOT))
    from autonomy.mission import fly_until
    from autonomy.search.plans import NestedLawnmower
    from autonomy.search.state import estimate_from_top

    m, name = _open(world, seed, worlds)
    field = m.plume()
    s = fly_until(m, math.inf, ROOT / "trees" / "robust_search.xml").search
    row: dict = {"world": name}
    plan = s.final_plan
    if not isinstance(plan, NestedLawnmower):
        return row
    truths = list(field.sources_xy)
    err = lambda p: min(math.dist((p[0], p[1]), src) for src in truths)  # noqa: E731
    blocks = s.blocks_of(plan)
    o = s.block_readings(blocks)
    if not len(o):
        return row
    up = s.up_current_direction()
    est = lambda pts, vals: estimate_from_top(pts, vals, up, s.top_fraction, s.up_current)  # noqa: E731
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    pts, duration = o[:, 1:3], float(o[:, 0].max() - o[:, 0].min()) + 120.0
    passes = [o[:, 4]]
    for k in (1, 2):
        again = np.asarray(field.sample(o[:, 0] + k * duration, o[:, 1], o[:, 2], o[:, 3]), dtype=float)
        passes.append(again + m.sim.sensor_noise * rng.standard_normal(len(o)))
    side, sw = plan.block_side / 9.0, plan.block_sw
    c2, min2 = persistent_bins(passes[:2], pts, sw, side)
    c3, min3 = persistent_bins(passes, pts, sw, side)
    _, mean3 = persistent_bins(passes, pts, sw, side, combine=np.mean)
    instants = np.arange(600.0, m.safety.timeout_s, 600.0)
    time_mean = np.nanmean([np.asarray(field.sample(np.full(len(o), t), o[:, 1], o[:, 2], o[:, 3]), dtype=float)
                            for t in instants], axis=0)
    row.update({"vent_in_block": any(b.block_sw[0] <= x <= b.block_sw[0] + b.block_side
                                     and b.block_sw[1] <= y <= b.block_sw[1] + b.block_side
                                     for x, y in truths for b in blocks),
                "one pass": err(est(pts, passes[0])),
                "two passes pooled": err(est(np.vstack([pts, pts]), np.concatenate(passes[:2]))),
                "three passes pooled": err(est(np.vstack([pts] * 3), np.concatenate(passes))),
                "min of 2 passes": err(est(c2, min2)) if len(c2) else math.inf,
                "min of 2, best bin": err(c2[int(np.argmax(min2))]) if len(c2) else math.inf,
                "min of 3 passes": err(est(c3, min3)) if len(c3) else math.inf,
                "mean of 3 passes": err(est(c3, mean3)) if len(c3) else math.inf,
                "time-mean": err(est(pts, time_mean))})
    spots = distinct_top_bins(bin_means(pts, passes[0], sw, side), sw, side)
    if spots:
        means = revisit(field, spots, plan.depth, float(o[:, 0].max()) + 60.0, 1800.0, 60.0, m.sim.sensor_noise, rng)
        row["revisit 4 spots, 30 min"] = err(spots[int(np.argmax(means))])
        row["best of the 4 spots"] = min(err(p) for p in spots)
    else:
        row["revisit 4 spots, 30 min"] = row["best of the 4 spots"] = math.inf
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=1, help="the family's seed")
    ap.add_argument("--worlds", type=int, default=40)
    ap.add_argument("--particle", type=int, default=None, metavar="SEED",
                    help="the particle worlds cached for this seed instead of the family's")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    a = ap.parse_args(argv)
    if a.particle is not None:
        cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "nestsearch" / "particle_worlds"
        worlds: list[str | int] = sorted(glob.glob(str(cache / f"seed{a.particle}" / "pw-*.toml")))
        if not worlds:
            print(f"error: no particle worlds cached for seed {a.particle} under {cache}: "
                  f"build them with python bench/particle_worlds.py --seed {a.particle}", file=sys.stderr)
            return 2
    else:
        worlds = list(range(a.worlds))
    jobs = [(w, a.seed, a.worlds) for w in worlds]
    rows = []
    import multiprocessing as mp

    with mp.Pool(max(1, a.workers)) as pool:
        for row in pool.imap(study_one, jobs):
            rows.append(row)
            print(f"flown {len(rows)}/{len(jobs)}", file=sys.stderr, flush=True)
    print("| world | vent in block | " + " | ".join(READINGS) + " |")
    print("|---|---|" + "---|" * len(READINGS))
    scored = [r for r in rows if "one pass" in r]
    for r in rows:
        if "one pass" not in r:
            print(f"| {r['world']} | not localized in a block |")
            continue
        print(f"| {r['world']} | {'yes' if r['vent_in_block'] else 'no'} | "
              + " | ".join(f"{r[k]:.0f}" for k in READINGS) + " |")
    print(f"\nwithin 50 m of a true source, of {len(scored)} missions localized in a block "
          f"({sum(r['vent_in_block'] for r in scored)} holding a true source):")
    for k in READINGS:
        ok = sum(r[k] <= 50 for r in scored)
        gained = sum(r[k] <= 50 < r["one pass"] for r in scored)
        lost = sum(r["one pass"] <= 50 < r[k] for r in scored)
        print(f"  {k:20s} {ok:3d}  (+{gained} -{lost})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
