"""bench/particle_worlds.py, the second world model the trees are checked on: its draws keep the
family's ranges, and a world read back through the mission's FVCOM reader is the plume it
simulated (the vent at its normalised reading, its currents, nothing up-current)."""

from __future__ import annotations

import math

import numpy as np
from bench_scripts import load_bench_script

pw = load_bench_script("particle_worlds")


def test_draws_are_seeded_and_keep_the_family_ranges():
    worlds = [pw.draw_world(i, 7) for i in range(30)]
    assert pw.draw_world(3, 7) == worlds[3]
    assert pw.draw_world(3, 8) != worlds[3]
    for w in worlds:
        assert 300 <= math.dist(w.start, w.vent) <= 1000
        assert all(50 <= c <= pw.REGION_M - 50 for c in w.start)
        assert all(0.25 * pw.REGION_M <= c <= 0.75 * pw.REGION_M for c in w.vent)
        assert 10 <= w.radius_m <= 60 and 1.5 <= w.layer_depth_m <= 5.2
        assert math.hypot(*w.mean_current) <= 0.05 and math.hypot(*w.tide_major) <= 0.1
        places = [w.vent] + [(x, y) for x, y, _ in w.decoys]
        assert all(math.dist(a, b) >= 150 for i, a in enumerate(places) for b in places[i + 1:])
        assert all(0.3 <= s <= 0.9 for _, _, s in w.decoys)
    assert {len(w.decoys) for w in worlds} == {0, 1, 2}


def test_a_world_reads_back_through_the_fvcom_reader(tmp_path):
    from autonomy.config import load_mission
    from sim.worlds import attach_world

    w = pw.draw_world(2, 1)
    mission, _ = pw.build(w, tmp_path)
    m = load_mission(str(mission))
    field = attach_world(m)
    assert field is not None
    assert m.true_source_3d() is not None and math.dist(m.true_source_3d()[:2], w.vent) < 0.01

    times = np.arange(0.0, 3 * 3600.0 + 1, pw.RECORD_S)
    at_vent = field.sample(times, np.full_like(times, w.vent[0]), np.full_like(times, w.vent[1]),
                           np.full_like(times, w.layer_depth_m))
    # normalised at the vent's nearest node and layer: the exact point reads within the mesh's
    # interpolation of it
    assert 60 < float(np.mean(at_vent)) < 160
    # 600 m up-current of the vent, against the mean current, no dye has gone
    up = np.array(w.vent) - 600 * np.array(w.mean_current) / math.hypot(*w.mean_current)
    far = field.sample(times, np.full_like(times, up[0]), np.full_like(times, up[1]),
                       np.full_like(times, w.layer_depth_m))
    assert float(np.nanmax(far)) < 0.05 * float(np.mean(at_vent))

    # the currents the particles were carried by are the file's, as the simulated vehicle reads them
    _, currents = pw.simulate(w)
    for r in (0, 7, 20):
        east, north = field.current(r * pw.RECORD_S, *w.vent, w.layer_depth_m)
        assert math.isclose(east, currents[r, 0], abs_tol=1e-6)
        assert math.isclose(north, currents[r, 1], abs_tol=1e-6)


def test_the_time_mean_top_is_found_where_the_dye_peaks(tmp_path):
    w = pw.draw_world(2, 1)
    _, nc = pw.build(w, tmp_path)
    offset = pw.time_mean_top_offset(nc, w, 12600.0, (0.7, 5.6))
    # a compact vent in a steady current: its top lies just down-current, within two mesh steps
    assert offset < 2.5 * pw.MESH_STEP_M
