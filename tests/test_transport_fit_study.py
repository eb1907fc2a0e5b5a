"""The transport-model fit of bench/study_transport_fit.py: it must invert its own model, or the
study's figures (docs/robust-search-log.md, "Tried and dropped") say nothing about the method."""

from __future__ import annotations

import math

import numpy as np
from bench_scripts import load_bench_script

study = load_bench_script("study_transport_fit")
fit_plume, puff_stream = study.fit_plume, study.puff_stream


def _lawnmower(step_m: float = 5.0, spacing_m: float = 50.0, half_m: float = 225.0) -> np.ndarray:
    xs = np.arange(-half_m, half_m + 1e-9, step_m)
    ys = np.arange(-half_m, half_m + 1e-9, spacing_m)
    x, y = np.meshgrid(xs, ys)
    return np.c_[x.ravel(), y.ravel()]


def _readings(xy: np.ndarray, source, radius_m: float, drift, peak: float = 80.0, noise: float = 0.3, seed: int = 3):
    theta = np.array([*source, 0.0, math.log(radius_m), math.log(0.1), *drift, 0.05])
    theta[2] = math.log(peak / puff_stream(theta, xy).max())
    return puff_stream(theta, xy) + np.random.default_rng(seed).normal(0.0, noise, len(xy))


def test_a_trail_in_a_current_is_traced_to_its_head_not_its_maximum():
    xy = _lawnmower()
    values = _readings(xy, (20.0, -30.0), 80.0, (0.01, 0.0))        # drifting east: the top lies east
    top = xy[int(np.argmax(values))]
    assert top[0] - 20.0 > 60.0                                       # the maximum is well down-current
    fit = fit_plume(xy, values, (float(top[0]), float(top[1])), up_current=(-1.0, 0.0))
    assert fit is not None and math.dist((fit.x, fit.y), (20.0, -30.0)) < 15.0
    assert fit.drift[0] > 0.0 and fit.explained > 0.9 and 50.0 < fit.radius_m < 110.0


def test_without_a_drift_the_source_is_the_dome_centre():
    xy = _lawnmower()
    values = _readings(xy, (-40.0, 10.0), 30.0, (0.0, 0.0))
    fit = fit_plume(xy, values, (0.0, 0.0))
    assert fit is not None and math.dist((fit.x, fit.y), (-40.0, 10.0)) < 10.0


def test_too_few_or_flat_readings_give_no_fit():
    xy = _lawnmower()[:40]
    assert fit_plume(xy, np.full(len(xy), 3.0), (0.0, 0.0)) is None
    assert fit_plume(_lawnmower(), np.full(len(_lawnmower()), 3.0), (0.0, 0.0)) is None
