<?xml version="1.0" encoding="UTF-8"?>
<!--
  A robust nested search (bench strategy "robust"): the paper's steps (nested_search.xml) plus
  ingredients for worlds the paper's rules were not tuned on, each one node, so each can be
  measured by taking it out (trees/ablation/, docs/benchmark.md):

    FollowPlumeDepth          while the coarse and nested surveys fly, undulate through a band
                              about the survey depth and move that depth toward the strongest
                              readings after each descent and ascent: a plume layer that tilts
                              away from the depth of first contact is followed (the paper's
                              section VII), and every reading in the band is survey data
    EndLinesRelative          a track line also ends past the plume's core, below half the
                              strongest section seen (for plumes above plume_t everywhere)
    CloseContour              survey a maximum's unsampled neighbours before refining it
    RefineFromTrailHead       before the first localization, refine a 150 m maximum from the
                              up-current head of its strong core (bins reading half of it, joined
                              to it), kept within one bin of it (reach_bins 1): a burst passing
                              down a pulsing trail outreads the source's own bin
    FinalSurveyDue            when only a final survey still fits before the timeout, fly it
                              around the best maximum: a mission with a candidate does not time out
    PickRobustMaximum         maxima within the sensor noise are ranked by their mean; after the
                              first localization, the strongest unexplained maximum is checked
                              (none localized within 1.5 of its own level's bins: 225 m at 150 m,
                              75 m at 50 m, beyond the final block)
    RobustSearchFinished      ... while one nearly as strong is left and fits in the time, and
                              the strongest localized source is reported
    EstimateSourceFromTop     the source is estimated from the final survey's top (readings within
                              10 % of its strongest): their centre, moved three quarters of the
                              way to the top's up-current edge (the trail runs down-current of its
                              source), not whichever bin read highest on a flat or saturated top
    EstimateInsideFinalSurvey / RecentreFinalSurvey
                              while time allows, follow a final survey by one centred on its
                              estimate (the rows not flown yet), at most twice: the top may go on
                              beyond the block, and a pulsing plume gets a second, later pass whose
                              readings join the estimate (edge_bins 4.5, half the block's 9 bins:
                              every estimate not at the block's very centre)
    OpenEdgesExplored         then, with the time left, survey beyond the map's edge where the
                              plume runs on past it, far from every localized source (a coarse
                              bin reading half the strongest localized, beside a bin never
                              sampled; at most 4), and fly a final survey on any maximum that shows
                              which no localized source explains: the first plume met may be a
                              weaker vent's, the source's never mapped

  The dynamic lawnmowers fly in the paper's order (the last pushed first). An evidence-first order
  (the node OrderQuadrantsByEvidence, still in the library) was an ingredient until it measured no
  better than the fixed order anywhere it was flown (docs/robust-search-log.md, "The quadrant order
  on the paper's region").

  Blackboard keys and the safety subtree as in nested_search.xml.
-->
<root BTCPP_format="4" main_tree_to_execute="RobustSearch">
  <include path="safety.xml"/>
  <BehaviorTree ID="RobustSearch">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <EstimateSourceFromTop search="{search}" fraction="0.1" up_current="0.75"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <RobustSearchFinished search="{search}" state="{state}" status="{status}"/>
          <Fallback name="CentredOnTheEstimate" memory="false">
            <EstimateInsideFinalSurvey search="{search}" state="{state}" status="{status}" edge_bins="4.5"/>
            <RecentreFinalSurvey search="{search}" state="{state}" course="{course}"/>
          </Fallback>
          <OpenEdgesExplored search="{search}" state="{state}" status="{status}" course="{course}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilDone">
          <Sequence name="DepthAdaptive" memory="false">
            <FollowPlumeDepth search="{search}" state="{state}" band_m="0" undulation_depth="{undulation_depth}"/>
            <Fallback name="RobustSearch" memory="false">
              <RobustSearchFinished search="{search}" state="{state}" status="{status}"/>
              <Sequence name="CommitBeforeTimeout" memory="false">
                <FinalSurveyDue search="{search}" state="{state}" status="{status}" around="{final_around}"/>
                <FlyFinalSurvey search="{search}" state="{state}" around="{final_around}" course="{course}"/>
              </Sequence>
              <Sequence name="RefineMaximum" memory="false">
                <PickRobustMaximum search="{search}" state="{state}" status="{status}" maximum="{maximum}"/>
                <CloseContour search="{search}" state="{state}" maximum="{maximum}" depth="{undulation_depth}" course="{course}"/>
                <RefineFromTrailHead search="{search}" maximum="{maximum}" refine_at="{refine_at}" reach_bins="1"/>
                <FlyNestedLawnmower search="{search}" state="{state}" maximum="{refine_at}" depth="{undulation_depth}" course="{course}"/>
              </Sequence>
              <Sequence name="SurveyQuadrants" memory="false">
                <PlumeDetected search="{search}"/>
                <EndLinesRelative search="{search}"/>
                <FlyNextDynamicLawnmower search="{search}" state="{state}" depth="{undulation_depth}" course="{course}"/>
              </Sequence>
              <FlySpiralWithProfiles search="{search}" state="{state}" survey_depth="{survey_depth}" course="{course}"/>
            </Fallback>
          </Sequence>
        </KeepRunningUntilFailure>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
