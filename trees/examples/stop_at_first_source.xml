<?xml version="1.0" encoding="UTF-8"?>
<!--
  Worked edit 2 (docs/editing-trees.md): the several-sources tree made to stop at the first
  localized source. Added: Localized as the first child of the search's Fallback (its goal), and
  SearchFinished (localized or exhausted) instead of SearchExhausted to end the mission.
-->
<root BTCPP_format="4" main_tree_to_execute="StopAtFirstSource">
  <include path="../safety.xml"/>
  <BehaviorTree ID="StopAtFirstSource">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <SearchFinished search="{search}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilExhausted">
          <Fallback name="SearchForSources" memory="false">
            <Localized search="{search}"/>
            <Sequence name="RefineMaximum" memory="false">
              <PickUnexplainedMaximum search="{search}" separation_m="0" maximum="{maximum}"/>
              <FlyNestedLawnmower search="{search}" state="{state}" maximum="{maximum}" course="{course}"/>
            </Sequence>
            <Sequence name="SurveyQuadrants" memory="false">
              <PlumeDetected search="{search}"/>
              <FlyNextDynamicLawnmower search="{search}" state="{state}" course="{course}"/>
            </Sequence>
            <FlySpiralWithProfiles search="{search}" state="{state}" survey_depth="{survey_depth}" course="{course}"/>
          </Fallback>
        </KeepRunningUntilFailure>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
