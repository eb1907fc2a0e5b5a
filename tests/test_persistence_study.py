"""The per-bin persistence reading of bench/study_persistence.py: a burst that passes through one
pass must not outrank the place the plume stays, or the study's figures (docs/robust-search-log.md,
"Tried and dropped") say nothing about reading persistence."""

from __future__ import annotations

import numpy as np
from bench_scripts import load_bench_script

from autonomy.search.state import estimate_from_top

study = load_bench_script("study_persistence")


def _block(side_m: float = 150.0, step_m: float = 4.0) -> np.ndarray:
    xs = np.arange(step_m / 2, side_m, step_m)
    x, y = np.meshgrid(xs, xs)
    return np.c_[x.ravel(), y.ravel()]


def _dome(points: np.ndarray, centre, peak: float, radius_m: float) -> np.ndarray:
    return peak * np.exp(-np.sum((points - np.asarray(centre)) ** 2, axis=1) / (2 * radius_m**2))


def test_a_passing_burst_outshines_the_vent_in_one_pass_but_not_in_the_minimum_of_two():
    pts = _block()
    vent, burst = (40.0, 40.0), (115.0, 110.0)
    first = _dome(pts, vent, 60.0, 15.0) + _dome(pts, burst, 150.0, 15.0)  # a burst passing
    second = _dome(pts, vent, 60.0, 15.0)                                    # gone on the next pass
    one = estimate_from_top(pts, first, None, 0.1, 0.0)
    assert np.hypot(one[0] - burst[0], one[1] - burst[1]) < 10.0
    centres, low = study.persistent_bins([first, second], pts, (0.0, 0.0), 150.0 / 9)
    assert len(centres) == 81                                                # every bin read twice
    best = centres[int(np.argmax(low))]
    assert np.hypot(best[0] - vent[0], best[1] - vent[1]) < 150.0 / 9
    mean_centres, mean = study.persistent_bins([first, second], pts, (0.0, 0.0), 150.0 / 9, combine=np.mean)
    top = mean_centres[int(np.argmax(mean))]
    assert np.hypot(top[0] - burst[0], top[1] - burst[1]) < 150.0 / 9          # the mean still follows it


def test_bins_read_once_or_on_one_pass_only_are_left_out():
    pts = np.array([[1.0, 1.0], [2.0, 2.0], [20.0, 1.0], [40.0, 1.0], [41.0, 2.0]])
    means = study.bin_means(pts, np.array([1.0, 3.0, 5.0, 7.0, 9.0]), (0.0, 0.0), 16.0)
    assert means == {(0, 0): 2.0, (2, 0): 8.0}                               # (1, 0) holds one reading
    centres, low = study.persistent_bins([np.array([1.0, 3.0, 5.0, 7.0, 9.0]), np.array([4.0, 4.0, 5.0, 1.0, 1.0])],
                                         pts, (0.0, 0.0), 16.0)
    assert centres.tolist() == [[8.0, 8.0], [40.0, 8.0]] and low.tolist() == [2.0, 1.0]
