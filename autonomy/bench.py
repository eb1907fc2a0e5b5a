"""``nestsearch bench speed``: how fast the default mission flies with recording off.

Prints simulated seconds per wall second and the tree's tick time (median, p99) over a few
repeats; the target on a 2-core machine is at least 2,000x real time and a tick p99 under 2 ms.
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

from autonomy.config import load_mission
from autonomy.mission import run_mission


def speed(mission_path: str | None, repeat: int = 3, json_path: str | None = None) -> int:
    """Fly the mission ``repeat`` times; print and optionally write the figures."""
    mission = load_mission(mission_path)
    mission.plume()  # build or load the plume once, outside the timing
    runs = []
    for k in range(max(1, repeat)):
        print(f"[{k + 1}/{repeat}] flying {mission.name} ...", file=sys.stderr, flush=True)
        s = run_mission(mission)
        runs.append(s)
    speeds = [s["sim_time_s"] / s["wall_time_s"] for s in runs]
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
        "targets": {"speedup_min": 2000, "tick_ms_p99_max": 2.0},
    }
    print(f"{figures['mission']}: {figures['outcome']}, {figures['sim_time_s']:.0f} s simulated in "
          f"{figures['wall_time_s_median']:.2f} s wall (median of {len(runs)})")
    print(f"  simulation speed  {figures['speedup_median']:.0f}x real time (slowest run {figures['speedup_min']:.0f}x; "
          f"target >= 2000x)")
    print(f"  tree tick         median {figures['tick_ms_median']:.3f} ms, p99 {figures['tick_ms_p99']:.3f} ms "
          f"(target p99 < 2 ms)")
    if json_path:
        Path(json_path).write_text(json.dumps(figures, indent=2))
    return 0
