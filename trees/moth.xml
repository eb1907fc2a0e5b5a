<?xml version="1.0" encoding="UTF-8"?>
<!--
  Baseline: a reactive plume tracer after Li, Farrell et al. (2006): surge up-current on
  contact, cast across the current on loss; then one survey at the final spacing where it declares the source.
  Blackboard keys as in nested_search.xml. See docs/benchmark.md.
-->
<root BTCPP_format="4" main_tree_to_execute="MothTracer">
  <BehaviorTree ID="MothTracer">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <ChooseStrategy planner="{planner}" strategy="moth"/>
      <Selector name="SafetyThenSearch" memory="false">
        <Sequence name="LinkLoss" memory="false">
          <LinkLost state="{state}" status="{status}"/>
          <SurfaceAndHold state="{state}" course="{course}"/>
        </Sequence>
        <Sequence name="DepthEnvelope" memory="false">
          <DepthEnvelopeViolated state="{state}" status="{status}"/>
          <RiseToSafeDepth state="{state}" course="{course}"/>
        </Sequence>
        <Sequence name="BatteryReserve" memory="false">
          <BatteryBelowReserve state="{state}" status="{status}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <Sequence name="StayInRegion" memory="false">
          <OutsideRegion state="{state}" status="{status}"/>
          <ReenterRegion state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <Sequence name="Timeout" memory="false">
          <MissionTimedOut state="{state}" status="{status}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <Sequence name="GpsFix" memory="false">
          <GpsFixDue state="{state}" status="{status}"/>
          <SurfaceForFix state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <Sequence name="MissionComplete" memory="false">
          <SearchFinished planner="{planner}"/>
          <ReturnToRecovery state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <Selector name="Search" memory="false">
          <FlyNestedLawnmower state="{state}" planner="{planner}" course="{course}"/>
          <TracePlumeUpCurrent state="{state}" planner="{planner}" course="{course}"/>
        </Selector>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
