"""``nestsearch bench speed``: how fast the default mission flies with recording off.

Prints simulated seconds per wall second and the tree's tick time (median, p99) over a few
repeats; the target on a 2-core machine is at least 2,000x real time and a tick p99 under 2 ms.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from autonomy.config import load_mission
from autonomy.mission import run_mission
from sim.worlds import attach_world


def speed(mission_path: str | None, repeat: int = 3, json_path: str | None = None) -> int:
    """Fly the mission ``repeat`` times; print and optionally write the figures."""
    mission = load_mission(mission_path)
    attach_world(mission)  # build or load the plume once, outside the timing
    runs = []
    for k in range(max(1, repeat)):
        print(f"[{k + 1}/{repeat}] flying {mission.name} ...", file=sys.stderr, flush=True)
        s = run_mission(mission)
        runs.append(s)
    speeds = [s["sim_time_s"] / s["wall_time_s"] for s in runs]
    plume = plume_rates(mission)
    print("flying 4 benchmark variations on every core ...", file=sys.stderr, flush=True)
    from autonomy.benchmark import bench

    par = bench(str(mission.path), ["nested"], max(4, os.cpu_count() or 1), 1, None, None, None, None, None,
                quiet=True)
    figures = {
        "mission": mission.name,
        "repeats": len(runs),
        "outcome": runs[0]["outcome"],
        "sim_time_s": runs[0]["sim_time_s"],
        "ticks": runs[0]["ticks"],
        "wall_time_s_median": round(statistics.median(s["wall_time_s"] for s in runs), 3),
        "speedup_median": round(statistics.median(speeds), 1),
        "speedup_min": round(min(speeds), 1),
        "tick_ms_median": round(statistics.median(s["tick_ms"]["median"] for s in runs), 4),
        "tick_ms_p99": round(max(s["tick_ms"]["p99"] for s in runs), 4),
        "plume_scalar_samples_per_s": plume["scalar_per_s"],
        "plume_vector_samples_per_s": plume["vector_per_s"],
        "missions_per_minute": par["missions_per_minute"],
        "cores": os.cpu_count(),
        "targets": {"speedup_min": 2000, "tick_ms_p99_max": 2.0, "missions_per_minute_min": 20},
    }
    print(f"{figures['mission']}: {figures['outcome']}, {figures['sim_time_s']:.0f} s simulated in "
          f"{figures['wall_time_s_median']:.2f} s wall (median of {len(runs)})")
    print(f"  simulation speed  {figures['speedup_median']:.0f}x real time (slowest run {figures['speedup_min']:.0f}x; "
          f"target >= 2000x)")
    print(f"  tree tick         median {figures['tick_ms_median']:.3f} ms, p99 {figures['tick_ms_p99']:.3f} ms "
          f"(target p99 < 2 ms)")
    print(f"  plume sampling    {figures['plume_scalar_samples_per_s']:,.0f} single points/s, "
          f"{figures['plume_vector_samples_per_s']:,.0f} points/s in 100,000-point calls")
    print(f"  benchmark         {figures['missions_per_minute']:.0f} nested missions/min on {figures['cores']} cores "
          f"(target: 100 in under 5 min, i.e. >= 20/min)")
    if json_path:
        Path(json_path).write_text(json.dumps(figures, indent=2))
    return 0


def plume_rates(mission) -> dict:
    """Plume samples per second: one point per call (the simulator's use) and 100,000 per call."""
    field = mission.plume()
    rng = np.random.default_rng(0)
    xs = [v[0] for v in mission.region.vertices] if mission.region else [0.0, 1500.0]
    ys = [v[1] for v in mission.region.vertices] if mission.region else [0.0, 1500.0]
    n = 20000
    px = rng.uniform(min(xs), max(xs), n)
    py = rng.uniform(min(ys), max(ys), n)
    pz = rng.uniform(mission.search.profile_min_depth, mission.search.profile_max_depth, n)
    t0 = time.perf_counter()
    for k in range(n):
        field.sample(float(k), float(px[k]), float(py[k]), float(pz[k]))
    scalar = n / (time.perf_counter() - t0)
    m = 100_000
    vx = rng.uniform(min(xs), max(xs), m)
    vy = rng.uniform(min(ys), max(ys), m)
    vz = rng.uniform(mission.search.profile_min_depth, mission.search.profile_max_depth, m)
    t0 = time.perf_counter()
    field.sample(rng.uniform(0, 3600, m), vx, vy, vz)
    vector = m / (time.perf_counter() - t0)
    return {"scalar_per_s": round(scalar), "vector_per_s": round(vector)}
