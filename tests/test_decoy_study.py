"""bench/study_decoys.py: the figures read from a mission's readings on the coarse grid."""

import numpy as np

from tests.bench_scripts import load_bench_script

study = load_bench_script("study_decoys")


def test_open_edge_vent_bin_and_the_strongest_reading_away_from_the_estimate():
    # readings on a 3 x 3 block of 150 m bins from the origin; the plume (>= plume_t 5) fills the
    # east column only; the vent lies two bins east of the block, never sampled
    xs, ys = np.meshgrid(np.arange(10.0, 450.0, 20.0), np.arange(10.0, 450.0, 20.0))
    xy = np.column_stack([xs.ravel(), ys.ravel()])
    values = np.where(xy[:, 0] >= 300, 20.0, 1.0)
    values[np.argmin(np.hypot(xy[:, 0] - 430, xy[:, 1] - 230))] = 60.0   # a strong reading at the block's east edge
    values[np.argmin(np.hypot(xy[:, 0] - 70, xy[:, 1] - 70))] = 40.0    # the reported source's neighbourhood
    f = study.map_figures(xy, values, (75.0, 75.0), [(700.0, 200.0)], 150.0, (0.0, 0.0), 5.0)
    assert f["vent_bin"] is None                  # bin (4, 1): no reading there
    assert f["open_edge"] == 2                    # the east column (2, j) is open: column 3 never sampled
    assert f["near"] == 40.0 and f["far"] == 60.0
    assert abs(f["far_to_vent_m"] - np.hypot(700 - 430, 200 - 230)) < 15

    # the vent inside the sampled block: its bin's strongest reading, and no open bin is 0 away
    g = study.map_figures(xy, values, (75.0, 75.0), [(420.0, 240.0)], 150.0, (0.0, 0.0), 5.0)
    assert g["vent_bin"] == 60.0 and g["open_edge"] == 0


def test_a_map_with_no_reading_at_plume_t_has_no_open_edge():
    xy = np.array([[10.0, 10.0], [200.0, 10.0]])
    f = study.map_figures(xy, np.array([1.0, 2.0]), (10.0, 10.0), [(500.0, 500.0)], 150.0, (0.0, 0.0), 5.0)
    assert f["open_edge"] is None and f["near"] == 1.0 and f["far"] == 2.0  # 190 m off: over a bin
