<?xml version="1.0" encoding="UTF-8"?>
<!--
  Worked edit 4 (docs/editing-trees.md): the paper's tree, made to go home when no plume has been
  detected after 75 minutes of mission time, instead of spiralling on until the timeout. Added:
  the GiveUpUndetected branch, after the safety subtree and before the search. MissionTimePassed
  counts the vehicle's clock from the start of the mission, so the GPS fixes that interrupt the
  spiral every 10 minutes do not restart it (a Timeout around the spiral would start again after
  each one).
-->
<root BTCPP_format="4" main_tree_to_execute="GiveUpUndetected">
  <include path="../safety.xml"/>
  <BehaviorTree ID="GiveUpUndetected">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <SearchFinished search="{search}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <Sequence name="GiveUpUndetected" memory="false">
          <MissionTimePassed state="{state}" seconds="4500"/>
          <Inverter>
            <PlumeDetected search="{search}"/>
          </Inverter>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}" reason="no plume detected in 75 min"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilLocalized">
          <Fallback name="NestedSearch" memory="false">
            <Localized search="{search}"/>
            <Sequence name="RefineMaximum" memory="false">
              <PickLocalMaximum search="{search}" maximum="{maximum}"/>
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
