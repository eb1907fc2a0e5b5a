<?xml version="1.0" encoding="UTF-8"?>
<!--
  Worked edit 3 (docs/editing-trees.md): the paper's tree with its guards taken from
  safety_with_sensor_watch.xml, which adds a guard that goes home when the sensor falls silent.
-->
<root BTCPP_format="4" main_tree_to_execute="SensorWatchMission">
  <include path="safety_with_sensor_watch.xml"/>
  <BehaviorTree ID="SensorWatchMission">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="SafetyWithSensorWatch" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <SearchFinished search="{search}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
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
