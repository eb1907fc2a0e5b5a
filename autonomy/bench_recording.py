"""``nestsearch bench recording``: what a rerun recording costs.

Flies the mission (default: the demo) twice with the recording off and twice with ``--rrd`` on,
keeps each side's best wall time, and prints the simulation speed (x real time) off and on, their
ratio (the issue's floor: on >= 1/4 of off) and the size of the .rrd (floor: < 50 MB).
Progress goes to stderr; ``--json PATH`` writes the figures.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

RATIO_FLOOR = 0.25
SIZE_LIMIT_MB = 50.0


def _fly(mission_path: str | None, rrd: Path | None) -> tuple[float, float, int]:
    """(sim time s, wall s, ticks) of one flight, recording to ``rrd`` when given."""
    from autonomy.config import load_mission
    from autonomy.mission import run_mission
    from sim.worlds import attach_world

    mission = load_mission(mission_path)
    attach_world(mission)  # load the field outside the timed flight, as `nestsearch run` does
    recorder = None
    if rrd is not None:
        from autonomy.recording import RerunRecorder

        recorder = RerunRecorder(rrd=str(rrd))
    t0 = time.perf_counter()
    summary = run_mission(mission, recorder=recorder)
    wall = time.perf_counter() - t0
    return summary["sim_time_s"], wall, summary["ticks"]


def recording(mission_path: str | None, json_path: str | None, repeat: int = 2) -> int:
    """Run the benchmark; print the figures; 0 when both floors hold, 1 otherwise."""
    import rerun  # noqa: F401  (import cost outside the timed flights)

    with tempfile.TemporaryDirectory(prefix="nestsearch-rrd-") as tmp:
        rrd = Path(tmp) / "bench.rrd"
        off, on = [], []
        for i in range(repeat):
            print(f"bench recording: flight {i + 1}/{repeat}, recording off ...", file=sys.stderr, flush=True)
            off.append(_fly(mission_path, None))
            print(f"bench recording: flight {i + 1}/{repeat}, recording on ...", file=sys.stderr, flush=True)
            on.append(_fly(mission_path, rrd))
        size_mb = rrd.stat().st_size / 2**20
    sim_s, wall_off, ticks = min(off, key=lambda r: r[1])
    _, wall_on, _ = min(on, key=lambda r: r[1])
    speed_off, speed_on = sim_s / wall_off, sim_s / wall_on
    ratio = speed_on / speed_off
    ok = ratio >= RATIO_FLOOR and size_mb < SIZE_LIMIT_MB
    print(f"recording off: {speed_off:7.0f}x real time ({wall_off:.2f} s wall, {ticks} ticks)")
    print(f"recording on:  {speed_on:7.0f}x real time ({wall_on:.2f} s wall)")
    print(f"ratio on/off:  {ratio:7.2f}  (floor {RATIO_FLOOR:g})")
    print(f"rrd size:      {size_mb:7.2f} MB (limit {SIZE_LIMIT_MB:g} MB)")
    print("ok" if ok else "FAILED: below a floor")
    if json_path:
        out = {"sim_time_s": sim_s, "ticks": ticks, "wall_off_s": round(wall_off, 3), "wall_on_s": round(wall_on, 3),
               "speed_off": round(speed_off, 1), "speed_on": round(speed_on, 1), "ratio": round(ratio, 3),
               "rrd_mb": round(size_mb, 2), "ok": ok}
        path = Path(json_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(out, indent=2))
    return 0 if ok else 1
