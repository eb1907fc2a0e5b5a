<?xml version="1.0" encoding="UTF-8"?>
<!--
  Baseline: a reactive plume tracer after Li, Farrell et al. (2006): surge up-current on contact,
  cast across the current on loss; then one survey at the final spacing where it declares the
  source. See docs/benchmark.md.
  Blackboard keys and the safety subtree as in nested_search.xml.
-->
<root BTCPP_format="4" main_tree_to_execute="MothTracer">
  <include path="safety.xml"/>
  <BehaviorTree ID="MothTracer">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <Selector name="SafetyThenSearch" memory="false">
        <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
        <Sequence name="MissionComplete" memory="false">
          <SearchFinished search="{search}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <KeepRunningUntilFailure name="UntilSurveyed">
          <Sequence name="TraceThenSurvey" memory="false">
            <TracePlumeUpCurrent search="{search}" state="{state}" declared="{declared}" course="{course}"/>
            <FlyFinalSurvey search="{search}" state="{state}" around="{declared}" course="{course}"/>
          </Sequence>
        </KeepRunningUntilFailure>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
