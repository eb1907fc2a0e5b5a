<?xml version="1.0" encoding="UTF-8"?>
<!--
  The robust tree (trees/robust_search.xml) with a vertical profile before each final survey
  only: once CloseContour has kept a maximum whose refinement is the final survey
  (RefinesToFinalSurvey), the vehicle profiles at its centre and the final survey flies at the
  plume's depth there. Coarser surveys stay at the detection's depth, so the maxima they compare
  were all read at one depth. A layer that tilts leaves the detection's depth off the plume at
  the vent.

  Flown and not kept (docs/robust-search-log.md, "How the robust tree was built"). It gained on synth's
  worlds (69 against 67 of the 120 development worlds, 68 against 66 of the 160 unseen) and lost
  on the particle worlds (17 against 22 of 80): there one profile reads whichever burst passes.
  It keeps the robust tree as it was then, with the evidence-first quadrant order
  (OrderQuadrantsByEvidence) that the robust tree has since dropped.
-->
<root BTCPP_format="4" main_tree_to_execute="RobustProfileBeforeFinal">
  <include path="../safety.xml"/>
  <BehaviorTree ID="RobustProfileBeforeFinal">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <EstimateSourceFromTop search="{search}" fraction="0.1" up_current="0.5"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <RobustSearchFinished search="{search}" state="{state}" status="{status}"/>
          <Fallback name="CentredOnTheEstimate" memory="false">
            <EstimateInsideFinalSurvey search="{search}" state="{state}" status="{status}" edge_bins="4.5"/>
            <RecentreFinalSurvey search="{search}" state="{state}" course="{course}"/>
          </Fallback>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilDone">
          <Fallback name="RobustSearch" memory="false">
            <RobustSearchFinished search="{search}" state="{state}" status="{status}"/>
            <Sequence name="CommitBeforeTimeout" memory="false">
              <FinalSurveyDue search="{search}" state="{state}" status="{status}" around="{final_around}"/>
              <FlyFinalSurvey search="{search}" state="{state}" around="{final_around}" course="{course}"/>
            </Sequence>
            <Sequence name="RefineMaximum" memory="false">
              <PickRobustMaximum search="{search}" state="{state}" status="{status}" maximum="{maximum}"/>
              <CloseContour search="{search}" state="{state}" maximum="{maximum}" course="{course}"/>
              <Fallback name="AtThePlumesDepthBeforeTheFinalSurvey" memory="false">
                <Inverter><RefinesToFinalSurvey search="{search}" maximum="{maximum}"/></Inverter>
                <Profiled search="{search}" tag="{maximum}"/>
                <FlyProfile search="{search}" state="{state}" tag="{maximum}" course="{course}"/>
              </Fallback>
              <FlyNestedLawnmower search="{search}" state="{state}" maximum="{maximum}" course="{course}"/>
            </Sequence>
            <Sequence name="SurveyQuadrants" memory="false">
              <PlumeDetected search="{search}"/>
              <OrderQuadrantsByEvidence search="{search}"/>
              <EndLinesRelative search="{search}"/>
              <FlyNextDynamicLawnmower search="{search}" state="{state}" course="{course}"/>
            </Sequence>
            <FlySpiralWithProfiles search="{search}" state="{state}" survey_depth="{survey_depth}" course="{course}"/>
          </Fallback>
        </KeepRunningUntilFailure>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
