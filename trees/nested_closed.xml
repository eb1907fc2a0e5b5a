<?xml version="1.0" encoding="UTF-8"?>
<!--
  Beyond the paper: closed contours. The paper's search (nested_search.xml) with one added step,
  CloseContour: before a local maximum is refined, its neighbours that hold no sample (the open side
  of its contour, often beyond a survey's edge) are surveyed at its own resolution; a bin that is no
  longer a maximum once its contour is closed is not refined. See docs/beyond-the-paper.md.
  Blackboard keys and the safety subtree as in nested_search.xml.
-->
<root BTCPP_format="4" main_tree_to_execute="NestedSearchClosedContours">
  <include path="safety.xml"/>
  <BehaviorTree ID="NestedSearchClosedContours">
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
              <CloseContour search="{search}" state="{state}" maximum="{maximum}" course="{course}"/>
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
