<?xml version="1.0" encoding="UTF-8"?>
<!--
  Baseline: an exhaustive boustrophedon over the whole region at final_spacing, the candidate being
  its strongest bin. `nestsearch bench` lifts the mission timeout and energy limit for it, to
  measure its full cost. See docs/benchmark.md.
  Blackboard keys and the safety subtree as in nested_search.xml.
-->
<root BTCPP_format="4" main_tree_to_execute="ExhaustiveLawnmower">
  <include path="safety.xml"/>
  <BehaviorTree ID="ExhaustiveLawnmower">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <SearchFinished search="{search}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilSurveyed">
          <FlyExhaustiveLawnmower search="{search}" state="{state}" course="{course}"/>
        </KeepRunningUntilFailure>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
