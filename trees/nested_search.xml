<?xml version="1.0" encoding="UTF-8"?>
<!--
  The paper's autonomous nested search (Branch et al., Algorithm 1) under the safety guards, as a
  BehaviorTree.CPP v4 tree (Groot2 opens it). Edit freely: see docs/editing-trees.md.

  Read the search from the bottom up, as the paper tells it: spiral with profiles until a profile
  detects the plume; then fly the four dynamic lawnmowers around the detection; whenever a survey
  completes, refine its strongest unvisited local maximum with a nested lawnmower, recursively,
  until a survey at final_spacing completes. Top down it is a Fallback toward one goal
  (postcondition first): already localized? else refine a maximum if one is pending, else fly the
  next quadrant if a plume was detected, else spiral. A guard that preempts the search and lets go
  gets the same answers from the search state, so the right step resumes.

  Blackboard keys the mission loop provides: {vehicle_state} read from the vehicle, {search} the
  search state (parameters from the mission's [search] table), {status} the safety status. The
  tree writes {course}, which the loop sends to the vehicle.

  This tree is the paper's method as the paper wrote it; its known flaws (fixed quadrant order,
  survey-edge maxima, a fixed survey depth) are discussed in docs/beyond-the-paper.md.
-->
<root BTCPP_format="4" main_tree_to_execute="NestedSearchMission">
  <include path="safety.xml"/>
  <BehaviorTree ID="NestedSearchMission">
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
