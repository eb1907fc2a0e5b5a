<?xml version="1.0" encoding="UTF-8"?>
<!--
  Baseline: oracle.xml read as the robust tree reads a final survey. Straight to the true source,
  {true_source}, which only the simulator provides, one survey at the final spacing around it, and
  the source estimated from that survey's top (EstimateSourceFromTop, as in robust_search.xml)
  rather than its best bin: how far the robust tree's reading of a final survey can go when the
  survey is placed right (bench strategy `oracle_top`). Unlike `oracle`, whose timeout and energy
  limit `nestsearch bench` lifts, it flies with the mission's own. See docs/benchmark.md.
  Blackboard keys and the safety subtree as in nested_search.xml.
-->
<root BTCPP_format="4" main_tree_to_execute="OracleReadByTop">
  <include path="safety.xml"/>
  <BehaviorTree ID="OracleReadByTop">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <EstimateSourceFromTop search="{search}" fraction="0.1" up_current="0.75"/>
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
