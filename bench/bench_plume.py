"""Plume benchmark: sampling speed and the default world's generation time.

    python bench/bench_plume.py [--world trees/chesapeake_world.toml] [--points 100000]

Prints (stdout): single-point sample median and p99 in microseconds, along a vehicle track (what
the simulator does every tick) and at scattered points; the time of one 100,000-point call; the
default world's generation time in a fresh cache and the time of the second, cached, run; the
file size. Targets: median < 50 us, 100k points < 0.2 s, generation < 60 s. Progress on stderr.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sim.fvcom import Placement, plume_from_file  # noqa: E402
from sim.plume_model import load_world  # noqa: E402
from sim.synth import default_cache_dir, effective_seed, ensure_world_file  # noqa: E402

ORIGIN = (38.695, -76.527)


def note(msg: str) -> None:
    print(f"bench_plume: {msg}", file=sys.stderr, flush=True)


def reflect(v: np.ndarray, lo: float = 50.0, hi: float = 1450.0) -> np.ndarray:
    """Fold a coordinate back and forth into [lo, hi] (the track bounces off the region's edges)."""
    span = hi - lo
    return lo + span - np.abs((v - lo) % (2 * span) - span)


def per_call_us(sample, t, x, y, z) -> np.ndarray:
    """Wall time of each scalar call, microseconds."""
    out = np.empty(len(t))
    clock = time.perf_counter_ns
    for i, args in enumerate(zip(t.tolist(), x.tolist(), y.tolist(), z.tolist())):
        t0 = clock()
        sample(*args)
        out[i] = clock() - t0
    return out / 1000.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", type=Path, default=ROOT / "trees" / "chesapeake_world.toml")
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--calls", type=int, default=20_000)
    args = ap.parse_args(argv)
    world = load_world(args.world)
    seed = effective_seed(world, 0)

    note(f"generating {args.world.name} in a fresh cache")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        _, cached = ensure_world_file(world, seed, Path(tmp), progress=lambda m: note("  " + m))
        fresh_s = time.perf_counter() - t0
        assert not cached
    ensure_world_file(world, seed, default_cache_dir())          # may generate: it is the user's cache
    t0 = time.perf_counter()
    path, cached = ensure_world_file(world, seed, default_cache_dir())
    second_s = time.perf_counter() - t0
    size_mb = path.stat().st_size / 1e6
    print(f"generation of {args.world.name}: {fresh_s:.2f} s fresh (target < 60 s); second run "
          f"{'from cache' if cached else 'generated'} in {second_s * 1000:.1f} ms; file {size_mb:.1f} MB")

    plume = plume_from_file(path, "DYE", "xy", Placement.from_section(world.placement), ORIGIN)
    rng = np.random.default_rng(1)
    n = args.calls
    # a vehicle track: 1.3 m/s, 1 s ticks, gentle turns, 2-4 m depth
    heading = np.cumsum(rng.normal(0, 0.02, n))
    x = reflect(750 + np.cumsum(1.3 * np.sin(heading)))
    y = reflect(300 + np.cumsum(1.3 * np.cos(heading)))
    t = np.arange(n, dtype=float)
    z = 3.0 + np.sin(t / 60.0)
    note(f"{n} scalar calls along a track")
    plume.sample(0.0, 750.0, 300.0, 3.0)                         # warm up
    track = per_call_us(plume.sample, t, x, y, z)
    print(f"single-point sample along a track: median {np.median(track):.1f} us, p99 "
          f"{np.percentile(track, 99):.1f} us (target median < 50 us)")
    xs, ys = rng.uniform(0, 1500, n), rng.uniform(0, 1500, n)
    ts, zs = rng.uniform(0, 12600, n), rng.uniform(0, 6, n)
    note(f"{n} scalar calls at scattered points")
    scattered = per_call_us(plume.sample, ts, xs, ys, zs)
    print(f"single-point sample at scattered points: median {np.median(scattered):.1f} us, p99 "
          f"{np.percentile(scattered, 99):.1f} us")

    m = args.points
    xs, ys = rng.uniform(0, 1500, m), rng.uniform(0, 1500, m)
    ts, zs = rng.uniform(0, 12600, m), rng.uniform(0, 6, m)
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        values = plume.sample(ts, xs, ys, zs)
        times.append(time.perf_counter() - t0)
    print(f"{m}-point call: median {np.median(times):.3f} s, best {min(times):.3f} s (target < 0.2 s); "
          f"{np.isfinite(values).mean() * 100:.0f}% finite")

    sfbofs = ROOT.parent / "shared" / "data" / "fvcom" / "sfbofs_subset.nc"
    if sfbofs.is_file():
        real = plume_from_file(sfbofs, "temp", "auto", Placement("clamp"), (37.8539, -122.5248))
        xs, ys = rng.uniform(2500, 6000, m), rng.uniform(0, 4500, m)
        ts, zs = rng.uniform(0, 30000, m), rng.uniform(0, 10, m)
        t0 = time.perf_counter()
        real.sample(ts, xs, ys, zs)
        vec = time.perf_counter() - t0
        one = per_call_us(real.sample, ts[:n], xs[:n], ys[:n], zs[:n])
        print(f"sfbofs_subset.nc temp: scalar median {np.median(one):.1f} us, p99 {np.percentile(one, 99):.1f} us; "
              f"{m}-point call {vec:.3f} s")
    else:
        note(f"{sfbofs} absent: real-data timing skipped")
    ok = np.median(track) < 50 and np.median(times) < 0.2 and fresh_s < 60 and math.isfinite(size_mb)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
