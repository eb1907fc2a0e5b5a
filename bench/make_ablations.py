"""Write trees/ablation/robust_no_*.xml: trees/robust_search.xml without one ingredient each.

Run after editing the robust tree (python bench/make_ablations.py); the test suite checks that
every ablation is the robust tree with exactly its ingredient taken out.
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


#: ablation name -> (what it takes out, in words; the edit)
ABLATIONS = {
    "quadrant_order": ("OrderQuadrantsByEvidence", _drop_line("OrderQuadrantsByEvidence")),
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


def main() -> None:
    robust = (TREES / "robust_search.xml").read_text()
    for name in ABLATIONS:
        path = TREES / "ablation" / f"robust_no_{name}.xml"
        path.write_text(ablation(name, robust))
        print(path.relative_to(TREES.parent))


if __name__ == "__main__":
    main()
