"""Write trees/ablation/robust_no_*.xml: trees/robust_search.xml without one ingredient each,
and trees/robust_trail_head.xml: the robust tree with its trail head unbound (no reach_bins).

Run after editing the robust tree (python bench/make_ablations.py); the test suite checks that
every ablation is the robust tree with exactly its ingredient taken out, and that the trail-head
variant is generated from the robust tree as it is.
"""

from __future__ import annotations

import re
from pathlib import Path

TREES = Path(__file__).resolve().parent.parent / "trees"


def _drop_line(tag: str):
    def edit(xml: str) -> str:
        out, n = re.subn(rf"\n[ \t]*<{tag}\b[^\n]*/>", "", xml)
        assert n >= 1, tag
        return out
    return edit


def _drop_block(kind: str, name: str):
    def edit(xml: str) -> str:
        out, n = re.subn(rf'\n[ \t]*<{kind} name="{name}".*?</{kind}>', "", xml, flags=re.S)
        assert n == 1, name
        return out
    return edit


def _set(tag: str, attr: str, value: str):
    def edit(xml: str) -> str:
        out, n = re.subn(rf'(<{tag}\b[^\n]*?{attr}=)"[^"]*"', rf'\1"{value}"', xml)
        assert n >= 1, tag
        return out
    return edit


def _attribute(tag: str, attr: str):
    def edit(xml: str) -> str:
        out, n = re.subn(rf"<{tag}\b([^\n]*?)(\s*/>)", rf"<{tag}\1 {attr}\2", xml)
        assert n >= 1, tag
        return out
    return edit


#: the surveys that fly the depth FollowPlumeDepth writes
SURVEYS_AT_DEPTH = ("CloseContour", "FlyNestedLawnmower", "FlyNextDynamicLawnmower")


def _fixed_depth(xml: str) -> str:
    """Without FollowPlumeDepth: its node and its DepthAdaptive sequence gone (the search's steps
    one level up again), and the surveys back at the depth fixed at first contact."""
    m = re.search(r'\n( *)<Sequence name="DepthAdaptive"[^\n]*>\n *<FollowPlumeDepth\b[^\n]*/>(.*?)\n\1</Sequence>',
                  xml, flags=re.S)
    assert m, "DepthAdaptive sequence"
    inner = m.group(2).replace("\n  ", "\n")
    out = xml[:m.start()] + inner + xml[m.end():]
    for tag in SURVEYS_AT_DEPTH:
        out, n = re.subn(rf'(<{tag}\b[^\n]*?) depth="\{{undulation_depth\}}"', r"\1", out)
        assert n == 1, tag
    assert "{undulation_depth}" not in out, "a survey not in SURVEYS_AT_DEPTH flies the undulation depth"
    return out


def _head_dropped(xml: str) -> str:
    """Without RefineFromTrailHead: its node gone and FlyNestedLawnmower refining ``{maximum}``."""
    out, n = re.subn(r"\n[ \t]*<RefineFromTrailHead\b[^\n]*/>", "", xml)
    assert n == 1, "RefineFromTrailHead"
    out, n = re.subn(r'(<FlyNestedLawnmower\b[^\n]*?maximum=)"\{refine_at\}"', r'\1"{maximum}"', out)
    assert n == 1, "FlyNestedLawnmower maximum={refine_at}"
    assert "{refine_at}" not in out, "a node still reads the trail head's refine_at"
    return out


#: ablation name -> (what it takes out, in words; the edit)
ABLATIONS = {
    "trail_head": ("RefineFromTrailHead (each maximum refined where it lies)", _head_dropped),
    "depth_following": ("FollowPlumeDepth (the surveys stay at the depth of first contact, as the paper's do)",
                        _fixed_depth),
    "relative_lines": ("EndLinesRelative", _drop_line("EndLinesRelative")),
    "closed_contours": ("CloseContour", _drop_line("CloseContour")),
    "time_planning": ("FinalSurveyDue (the CommitBeforeTimeout sequence)", _drop_block("Sequence", "CommitBeforeTimeout")),
    "unexplained_check": ("the unexplained-maximum check (check_unexplained=\"false\")",
                          _attribute("RobustSearchFinished", 'check_unexplained="false"')),
    "noise_ties": ("noise tie-breaks (noise_sd=\"0\")", _attribute("PickRobustMaximum", 'noise_sd="0"')),
    "top_estimate": ("EstimateSourceFromTop (the best bin is the source)", _drop_line("EstimateSourceFromTop")),
    "up_current": ("the up-current move of the top's centre (up_current=\"0\")", _set("EstimateSourceFromTop", "up_current", "0")),
    "second_look": ("the second look at a final survey whose estimate lies off its centre "
                    "(re-centred only near the block's edge, edge_bins=\"1.5\")",
                    _set("EstimateInsideFinalSurvey", "edge_bins", "1.5")),
    "recentre": ("the CentredOnTheEstimate fallback", _drop_block("Fallback", "CentredOnTheEstimate")),
    "open_edges": ("OpenEdgesExplored (no exploring with the time left)", _drop_line("OpenEdgesExplored")),
}


def ablation(name: str, robust_xml: str) -> str:
    """The robust tree's text without ingredient ``name``, with a header saying so."""
    what, edit = ABLATIONS[name]
    body = re.sub(r"<!--.*?-->\n", "", robust_xml, count=1, flags=re.S)
    body = body.replace('<include path="safety.xml"/>', '<include path="../safety.xml"/>')
    head = (f"<!-- Ablation of trees/robust_search.xml: the robust search without {what}.\n"
            "     Generated from it by bench/make_ablations.py; measures that ingredient (docs/benchmark.md). -->\n")
    body = body.replace("?>\n", "?>\n" + head, 1)
    return edit(body)


TRAIL_HEAD_HEADER = """<!--
  The robust search (robust_search.xml) with its trail head let reach as far up the core as it
  goes (bench strategy "robust_trail_head"): RefineFromTrailHead without reach_bins, so a 150 m
  maximum chosen before the first localization is replaced by the most up-current bin (against
  the mean current measured over the mission) of its whole strong core, the bins reading at
  least half of it joined to it through one another, however far that lies.

  For a compact, pulsing vent whose trail runs bins long: on the particle worlds
  (bench/particle_worlds.py) it succeeded in 44 of 160 where the robust tree without a trail head
  succeeded in 38 (the bound head of robust_search.xml: 43). It loses in tidal water with
  detached patches: on the default world it localizes a patch in 10 of 100 missions from any
  side and 10 of 50 from the south that the bound head gets right (85 against 95, 40 against 50;
  docs/robust-search-log.md, "Refining from the trail's head").

  Every other node, port and blackboard key as in robust_search.xml, from which
  bench/make_ablations.py generates this file.
-->
"""


def trail_head_variant(robust_xml: str) -> str:
    """The robust tree's text with its RefineFromTrailHead unbound (no ``reach_bins``)."""
    body = re.sub(r"<!--.*?-->\n", TRAIL_HEAD_HEADER, robust_xml, count=1, flags=re.S)
    body = body.replace('"RobustSearch">', '"RobustSearchFromTrailHead">', 2)
    body, n = re.subn(r'(<RefineFromTrailHead\b[^\n]*?) reach_bins="[^"]*"', r"\1", body)
    assert n == 1, "RefineFromTrailHead reach_bins"
    return body


def main() -> None:
    robust = (TREES / "robust_search.xml").read_text()
    for name in ABLATIONS:
        path = TREES / "ablation" / f"robust_no_{name}.xml"
        path.write_text(ablation(name, robust))
        print(path.relative_to(TREES.parent))
    path = TREES / "robust_trail_head.xml"
    path.write_text(trail_head_variant(robust))
    print(path.relative_to(TREES.parent))


if __name__ == "__main__":
    main()
