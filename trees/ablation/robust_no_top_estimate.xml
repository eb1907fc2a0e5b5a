<?xml version="1.0" encoding="UTF-8"?>
<!-- Ablation of trees/robust_search.xml: the robust search without EstimateSourceFromTop (the best bin is the source).
     Generated from it by bench/make_ablations.py; measures that ingredient (docs/benchmark.md). -->
<root BTCPP_format="4" main_tree_to_execute="RobustSearch">
  <include path="../safety.xml"/>
  <BehaviorTree ID="RobustSearch">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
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
