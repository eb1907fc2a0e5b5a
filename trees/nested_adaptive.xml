<?xml version="1.0" encoding="UTF-8"?>
<!--
  Beyond the paper: depth-adaptive search. The paper's search with one added step, FollowPlumeDepth,
  ticked before the others: while a lawnmower flies it undulates through a band around the survey
  depth and moves the survey depth toward the plume's strongest band; the lawnmowers fly the depth it
  writes ({undulation_depth}). The paper's section VII failure, a plume layer that tilts away from
  the depth fixed at first contact, is what it answers. See docs/beyond-the-paper.md.
  Blackboard keys and the safety subtree as in nested_search.xml.
-->
<root BTCPP_format="4" main_tree_to_execute="NestedSearchDepthAdaptive">
  <include path="safety.xml"/>
  <BehaviorTree ID="NestedSearchDepthAdaptive">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <SearchFinished search="{search}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilLocalized">
          <Sequence name="DepthAdaptiveSearch" memory="false">
            <FollowPlumeDepth search="{search}" state="{state}" band_m="0" undulation_depth="{undulation_depth}"/>
            <Fallback name="NestedSearch" memory="false">
              <Localized search="{search}"/>
              <Sequence name="RefineMaximum" memory="false">
                <PickLocalMaximum search="{search}" maximum="{maximum}"/>
                <FlyNestedLawnmower search="{search}" state="{state}" maximum="{maximum}" depth="{undulation_depth}" course="{course}"/>
              </Sequence>
              <Sequence name="SurveyQuadrants" memory="false">
                <PlumeDetected search="{search}"/>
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
