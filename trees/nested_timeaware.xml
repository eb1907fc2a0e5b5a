<?xml version="1.0" encoding="UTF-8"?>
<!--
  Beyond the paper: time-aware bins. The paper's search with PickLocalMaximum replaced by
  PickRecentLocalMaximum: when maxima are compared, a bin's max counts half for every hour since it
  was seen, so an old maximum does not outrank a live one. See docs/beyond-the-paper.md.
  Blackboard keys and the safety subtree as in nested_search.xml.
-->
<root BTCPP_format="4" main_tree_to_execute="NestedSearchTimeAware">
  <include path="safety.xml"/>
  <BehaviorTree ID="NestedSearchTimeAware">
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
              <PickRecentLocalMaximum search="{search}" half_life_s="3600" maximum="{maximum}"/>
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
