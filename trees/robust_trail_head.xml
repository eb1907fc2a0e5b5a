<?xml version="1.0" encoding="UTF-8"?>
<!--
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
<root BTCPP_format="4" main_tree_to_execute="RobustSearchFromTrailHead">
  <include path="safety.xml"/>
  <BehaviorTree ID="RobustSearchFromTrailHead">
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
                <RefineFromTrailHead search="{search}" maximum="{maximum}" refine_at="{refine_at}"/>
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
