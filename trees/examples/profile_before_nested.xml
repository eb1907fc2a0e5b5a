<?xml version="1.0" encoding="UTF-8"?>
<!--
  Worked edit 1 (docs/editing-trees.md): the paper's tree with a vertical profile before each
  nested survey, so that every refinement flies at the plume's depth where the maximum is. Added:
  the Fallback "ProfileFirst" (postcondition Profiled, then the action FlyProfile), between
  choosing the maximum and flying its nested lawnmower.
-->
<root BTCPP_format="4" main_tree_to_execute="ProfileBeforeNested">
  <include path="../safety.xml"/>
  <BehaviorTree ID="ProfileBeforeNested">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <SearchFinished search="{search}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilLocalized">
          <Fallback name="NestedSearch" memory="false">
            <Localized search="{search}"/>
            <Sequence name="RefineMaximum" memory="false">
              <PickLocalMaximum search="{search}" maximum="{maximum}"/>
              <Fallback name="ProfileFirst" memory="false">
                <Profiled search="{search}" tag="{maximum}"/>
                <FlyProfile search="{search}" state="{state}" tag="{maximum}" course="{course}"/>
              </Fallback>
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
