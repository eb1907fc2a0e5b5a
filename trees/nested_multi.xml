<?xml version="1.0" encoding="UTF-8"?>
<!--
  Beyond the paper: several sources. The paper's search without its goal check (Localized), so it
  goes on after a localization, and with PickLocalMaximum replaced by PickUnexplainedMaximum, which
  skips maxima near a source already localized; the mission completes when the search is exhausted
  (SearchExhausted), or at the timeout. Every final survey records a source. See
  docs/beyond-the-paper.md.
  Blackboard keys and the safety subtree as in nested_search.xml.
-->
<root BTCPP_format="4" main_tree_to_execute="NestedSearchSeveralSources">
  <include path="safety.xml"/>
  <BehaviorTree ID="NestedSearchSeveralSources">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <SearchExhausted search="{search}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilExhausted">
          <Fallback name="SearchForSources" memory="false">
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
