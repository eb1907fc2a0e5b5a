"""Several true sources: ``[plume] sources = [[x, y], ...]`` in any plume kind, checked against
``plume_t``, placed from a synthetic world's [[sources]], and scored one by one in the summary."""

from __future__ import annotations

from pathlib import Path

import pytest

from autonomy.config import load_mission
from autonomy.errors import UserError
from autonomy.mission import run_mission
from sim.plume_model import load_world
from sim.synth import synthetic_plume, world_sources_local
from sim.worlds import attach_world, detectable_world_sources, load_plume

ROOT = Path(__file__).resolve().parent.parent

BLOBS = """blobs = [
  { x = 820, y = 930, depth = 3.6, peak = 95, sigma_xy = 120, sigma_z = 1.4 },
  { x = 420, y = 1150, depth = 3.4, peak = 80, sigma_xy = 100, sigma_z = 1.4 },
]"""


def mission_with(tmp_path: Path, plume_tail: str) -> Path:
    """The two-source demo mission with its [plume] table's last lines replaced."""
    text = (ROOT / "trees" / "two_sources_2019.toml").read_text()
    head = text[: text.index("[plume]")]
    path = tmp_path / "m.toml"
    path.write_text(head + "[plume]\nkind = \"analytic\"\nmax_depth = 6.0\n" + plume_tail)
    return path


def test_declared_sources_are_the_true_sources_the_first_the_primary(tmp_path):
    m = load_mission(mission_with(tmp_path, BLOBS + "\nsources = [[420, 1150], [820, 930]]\n"))
    attach_world(m)
    assert m.true_sources() == [(420.0, 1150.0), (820.0, 930.0)]
    assert m.true_source() == (420.0, 1150.0)
    assert float(attach_world(m).sample(0.0, 820.0, 930.0, 3.6)) == pytest.approx(95.0, abs=0.5)   # field unchanged


def test_a_declared_source_below_plume_t_is_refused_naming_the_key(tmp_path):
    m = load_mission(mission_with(tmp_path, BLOBS + "\nsources = [[820, 930], [1400, 200]]\n"))
    with pytest.raises(UserError, match=r"m.toml: \[plume\] sources\[1\] = \[1400, 200\].*plume_t = 10"):
        attach_world(m)


def test_a_declared_source_outside_the_operating_region_is_refused_naming_the_key(tmp_path):
    far = BLOBS.replace("x = 420, y = 1150", "x = -300, y = 1150")  # a plume there, out of bounds
    m = load_mission(mission_with(tmp_path, far + "\nsources = [[820, 930], [-300, 1150]]\n"))
    with pytest.raises(UserError, match=r"m.toml: \[plume\] sources\[1\] = \[-300, 1150\]: lies 300 m outside"):
        attach_world(m)
    # just over the edge, within a success's reach of the region, it still counts
    near = BLOBS.replace("x = 420, y = 1150", "x = -20, y = 1150")
    m = load_mission(mission_with(tmp_path, near + "\nsources = [[820, 930], [-20, 1150]]\n"))
    assert attach_world(m) is not None and m.true_sources()[1] == (-20.0, 1150.0)


def test_a_plumes_own_source_outside_the_operating_region_is_refused_naming_where_it_came_from(tmp_path):
    """Without sources = [...] the truth is the first blob, or source_xy: out of bounds it cannot be scored."""
    first_far = BLOBS.replace("x = 820, y = 930", "x = 1000000, y = 930")
    with pytest.raises(UserError, match=r"m.toml: \[plume\] blobs\[0\] \(the first blob is the true source\): "
                                        r"the true source \(1000000, 930\) lies 998500 m outside"):
        attach_world(load_mission(mission_with(tmp_path, first_far + "\n")))
    shared = ROOT.parent / "shared" / "data" / "fvcom" / "sfbofs_subset.nc"
    if not shared.exists():
        pytest.skip("the SFBOFS subset is not in ../shared")
    text = (ROOT / "trees" / "sfbofs_temperature.toml").read_text().replace(
        'file = "../../shared/data/fvcom/sfbofs_subset.nc"', f'file = "{shared}"')
    path = tmp_path / "sf.toml"
    path.write_text(text + "source_xy = [1600, 3000]\n")      # 400 m west of the region
    with pytest.raises(UserError, match=r"sf.toml: \[plume\] source_xy: the true source \(1600, 3000\) lies 400 m outside"):
        attach_world(load_mission(path))
    path.write_text(text + "source_xy = [1990, 3000]\n")      # within a success's reach of its edge
    m = load_mission(path)
    assert attach_world(m) is not None and m.true_source() == (1990.0, 3000.0)


@pytest.mark.parametrize("value, where", [("[[1, 2], [3]]", r"sources\[1\] = \[3\]"),
                                          ("[]", "sources = \\[\\]"),
                                          ("[[1, \"a\"]]", r"sources\[0\]")])
def test_malformed_sources_name_the_key(tmp_path, value, where):
    with pytest.raises(UserError, match=where):
        load_plume({"kind": "fvcom", "file": "x.nc", "sources": eval(value)}, tmp_path, (0.0, 0.0), 0)


def test_an_analytic_count_of_sources_still_means_the_first_blobs(tmp_path):
    m = load_mission(mission_with(tmp_path, BLOBS + "\nsources = 2\n"))
    attach_world(m)
    assert m.true_sources() == [(820.0, 930.0), (420.0, 1150.0)]


def test_a_synthetic_worlds_second_vent_is_placed_and_declared(tmp_path):
    from tests.test_synth import TINY

    world = tmp_path / "two.toml"
    world.write_text(TINY.replace("[[sources]]\nx_m = 0.0\ny_m = 0.0\nstrength = 1.0\n",
                                  "[[sources]]\nx_m = 0.0\ny_m = 0.0\nstrength = 1.0\n"
                                  "[[sources]]\nx_m = 800.0\ny_m = -400.0\nstrength = 0.6\n"))
    section = {"kind": "synthetic", "world": world.name, "cache_dir": "cache", "scale_xy": 0.125,
               "source_at": [800.0, 900.0]}
    plume = synthetic_plume(section, tmp_path, (38.0, -76.0), seed=0)
    assert plume.sources_xy == [(800.0, 900.0), (900.0, 850.0)]   # 800 m east, 400 m south, scaled 1/8
    assert plume.source_xy == (800.0, 900.0)
    assert world_sources_local(load_world(world).params, _placement(section), None)[1] == (900.0, 850.0)


def _placement(section: dict):
    from sim.fvcom import Placement

    return Placement.from_section({**section, "time_outside": "clamp"})


def test_the_summary_scores_every_true_source(tmp_path):
    m = load_mission(mission_with(tmp_path, BLOBS + "\nsources = [[820, 930], [420, 1150]]\n"))
    s = run_mission(m)
    scores = s["true_source_scores"]
    assert [(d["x"], d["y"]) for d in scores] == [(820.0, 930.0), (420.0, 1150.0)]
    best = s["candidates"][0]
    for d in scores:
        assert d["error_m"] == pytest.approx(((best["x"] - d["x"]) ** 2 + (best["y"] - d["y"]) ** 2) ** 0.5, abs=0.01)
    assert sum(d["contained"] for d in scores) == 1          # the two are 460 m apart: one final block
    assert s["final_block"]["side"] == pytest.approx(150.0)


def test_a_worlds_own_vent_too_weak_to_detect_is_not_scored(tmp_path):
    from sim.plume import DeclaredSources

    m = load_mission(mission_with(tmp_path, BLOBS + "\n"))
    field = DeclaredSources(attach_world(m), [(820.0, 930.0), (420.0, 1150.0), (1400.0, 200.0)])
    kept = detectable_world_sources(m, field)
    assert kept.sources_xy == [(820.0, 930.0), (420.0, 1150.0)]     # (1400, 200) reads ~0 < plume_t
    assert detectable_world_sources(m, DeclaredSources(attach_world(m), [(820.0, 930.0), (420.0, 1150.0)])).sources_xy \
        == [(820.0, 930.0), (420.0, 1150.0)]
