<?xml version="1.0" encoding="UTF-8"?>
<!--
  Baseline: straight to the true source (known only in simulation), then one survey at the
  final spacing around it: the lower bound on distance. No timeout or battery guard.
  Blackboard keys as in nested_search.xml. See docs/benchmark.md.
-->
<root BTCPP_format="4" main_tree_to_execute="Oracle">
  <BehaviorTree ID="Oracle">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <ChooseStrategy planner="{planner}" strategy="oracle"/>
      <Selector name="SafetyThenSearch" memory="false">
        <Sequence name="LinkLoss" memory="false">
          <LinkLost state="{state}" status="{status}"/>
          <SurfaceAndHold state="{state}" course="{course}"/>
        </Sequence>
        <Sequence name="DepthEnvelope" memory="false">
          <DepthEnvelopeViolated state="{state}" status="{status}"/>
          <RiseToSafeDepth state="{state}" course="{course}"/>
        </Sequence>
        <Sequence name="StayInRegion" memory="false">
          <OutsideRegion state="{state}" status="{status}"/>
          <ReenterRegion state="{state}" status="{status}" course="{course}"/>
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
          <FlyToPoint state="{state}" planner="{planner}" course="{course}"/>
        </Selector>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
