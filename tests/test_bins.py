"""Survey bins: the fixed nested grid, sample statistics, local maxima and nesting (Fig. 5)."""

import math

from autonomy.search.bins import SurveyBins, bin_label, bin_slug


def test_samples_add_to_their_bin_with_mean_and_max():
    b = SurveyBins(150.0)
    for v in (2.0, 4.0, 9.0):
        b.add_sample(10.0, 20.0, v)
    b.add_sample(160.0, 20.0, 1.0)
    st = b.get((0, 0, 0))
    assert (st.count, st.mean, st.max) == (3, 5.0, 9.0)
    assert b.get((0, 1, 0)).count == 1


def test_nan_is_missing_data_not_a_zero():
    b = SurveyBins(150.0)
    b.add_sample(10.0, 10.0, math.nan)
    assert b.get((0, 0, 0)) is None
    b.add_sample(10.0, 10.0, 5.0)
    b.add_sample(10.0, 10.0, math.nan)
    assert b.get((0, 0, 0)).mean == 5.0


def test_grid_is_fixed_to_its_origin_and_negative_coordinates_floor():
    b = SurveyBins(100.0, origin=(50.0, 0.0))
    assert b.index(0, 49.0, -1.0) == (-1, -1)
    assert b.index(0, 151.0, 99.0) == (1, 0)
    assert b.nearest_vertex(96.0, 140.0) == (50.0, 100.0)
    assert b.nearest_vertex(110.0, 160.0) == (150.0, 200.0)


def fill(b, level, values):
    """values: {(i, j): v} -> one sample at each bin centre."""
    for (i, j), v in values.items():
        x, y = b.centre((level, i, j))
        b.add_sample(x, y, v)


def test_local_maximum_needs_all_eight_neighbours_smaller():
    b = SurveyBins(150.0)
    grid = {(i, j): 1.0 for i in range(5) for j in range(5)}
    grid[(2, 2)] = 9.0
    grid[(2, 3)] = 9.0  # a tie is not smaller: neither is a maximum
    fill(b, 0, grid)
    assert (0, 2, 2) not in b.local_maxima(0)
    grid[(2, 3)] = 8.0
    b2 = SurveyBins(150.0)
    fill(b2, 0, grid)
    assert b2.local_maxima(0)[0] == (0, 2, 2)
    assert (0, 2, 3) not in b2.local_maxima(0)


def test_unsampled_neighbours_count_as_smaller_unless_closed_contours_are_required():
    b = SurveyBins(150.0)
    fill(b, 0, {(0, 0): 5.0, (1, 0): 3.0})
    assert b.local_maxima(0) == [(0, 0, 0)]
    assert b.local_maxima(0, require_closed_contour=True) == []


def test_maxima_come_strongest_first():
    b = SurveyBins(150.0)
    fill(b, 0, {(0, 0): 5.0, (5, 5): 7.0, (10, 0): 6.0})
    assert b.local_maxima(0) == [(0, 5, 5), (0, 10, 0), (0, 0, 0)]


def test_partition_makes_the_fig5_block_of_81_bins_one_third_the_side():
    b = SurveyBins(150.0)
    block = b.partition((0, 4, 7))
    assert len(block) == 81 and len(set(block)) == 81
    assert all(k[0] == 1 for k in block)
    assert b.spacing(1) == 50.0
    # the block spans the maximum's neighbours: bins 3..5 x 6..8 of level 0
    x0, y0 = b.corner(block[0])
    assert (x0, y0) == (3 * 150.0, 6 * 150.0)
    xe, ye = b.corner(block[-1])
    assert (xe + 50.0, ye + 50.0) == (6 * 150.0, 9 * 150.0)
    # the maximum's own children are the centre 3 x 3
    centre = {(1, 12 + a, 21 + c) for a in range(3) for c in range(3)}
    assert centre <= set(block)


def test_samples_reach_finer_bins_only_where_partitioned():
    b = SurveyBins(150.0)
    b.add_sample(610.0, 1060.0, 3.0)
    assert b.get((1, 12, 21)) is None
    b.partition((0, 4, 7))
    b.add_sample(610.0, 1060.0, 4.0)
    assert b.get((1, 12, 21)).count == 1
    assert b.get((0, 4, 7)).count == 2
    # a finer bin outside any partitioned block stays empty
    b.add_sample(10.0, 10.0, 4.0)
    assert b.get((1, 0, 0)) is None


def test_one_notation_for_a_bin_names_level_index_and_side():
    bins = SurveyBins(spacing0=150.0)
    assert bin_label((1, 16, 16), bins.spacing(1)) == "bin 1/16/16 (50.0 m)"
    assert bin_label([2, 50, 49], bins.spacing(2)) == "bin 2/50/49 (16.7 m)"
    assert bin_slug((1, -2, 16)) == "L1_m2_16"
