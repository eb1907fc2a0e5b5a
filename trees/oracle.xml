<?xml version="1.0" encoding="UTF-8"?>
<!--
  Baseline: straight to the true source, {true_source}, which only the simulator provides, then one
  survey at the final spacing around it: the lower bound on distance. `nestsearch bench` lifts the
  mission timeout and energy limit for it. See docs/benchmark.md.
  Blackboard keys and the safety subtree as in nested_search.xml.
-->
<root BTCPP_format="4" main_tree_to_execute="Oracle">
  <include path="safety.xml"/>
  <BehaviorTree ID="Oracle">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <SearchFinished search="{search}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilSurveyed">
          <Sequence name="GoToTheSource" memory="false">
            <FlyToPoint search="{search}" state="{state}" point="{true_source}" course="{course}"/>
            <FlyFinalSurvey search="{search}" state="{state}" around="{true_source}" course="{course}"/>
          </Sequence>
        </KeepRunningUntilFailure>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
