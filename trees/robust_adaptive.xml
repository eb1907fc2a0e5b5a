<?xml version="1.0" encoding="UTF-8"?>
<!--
  The robust search (robust_search.xml, bench strategy "robust") made depth-adaptive (strategy
  "robust_adaptive"): FollowPlumeDepth, as in nested_adaptive.xml, is ticked before the search's
  steps, and the dynamic lawnmowers, the contour closing and the nested lawnmowers fly the depth it
  writes ({undulation_depth}). While they fly, the vehicle undulates through a band around the
  survey depth (three profile bins either side) and moves the survey depth half way toward the
  depth of the strongest readings after every descent and ascent. Every reading within the band
  is survey data: the bins and the top estimate take them all.

  For a plume layer that tilts away from the depth fixed at first contact (isopycnals tilted by a
  front or a slope current; the paper's section VII): on trees/tilted_2019.toml (5 m deeper per km)
  it succeeds in 30 of 30 missions, the robust tree in none. On the generated family and the
  particle worlds it is about even with the robust tree (docs/benchmark.md, "Dropping the
  quadrant order").

  Every other node, port and blackboard key as in robust_search.xml, from which
  bench/make_ablations.py generates this file.
-->
<root BTCPP_format="4" main_tree_to_execute="RobustSearchDepthAdaptive">
  <include path="safety.xml"/>
  <BehaviorTree ID="RobustSearchDepthAdaptive">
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
                <FlyNestedLawnmower search="{search}" state="{state}" maximum="{maximum}" depth="{undulation_depth}" course="{course}"/>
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
