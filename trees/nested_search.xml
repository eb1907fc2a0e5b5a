<?xml version="1.0" encoding="UTF-8"?>
<!--
  The paper's autonomous nested search under safety guards, as a BehaviorTree.CPP v4 tree
  (Groot2 opens it). Edit freely: see docs/editing-trees.md.

  Blackboard keys the mission loop provides each tick:
    {vehicle_state}  VehicleState read from the vehicle (simulator, Iver2 link or MAVLink)
    {planner}        the nested-search planner (Algorithm 1; its parameters come from the
                     mission file's [search] table)
    {status}         the safety status: GPS period, region, timeout, recovery point, battery reserve
  and it sends {course} (DesiredCourse) to the vehicle after the tick.

  Guards are Sequences without memory inside a Selector without memory: each is re-checked every
  tick, top first, and a guard that holds preempts everything below it. The search resumes where
  it stopped when the guard lets go.
-->
<root BTCPP_format="4" main_tree_to_execute="NestedSearchMission">
  <BehaviorTree ID="NestedSearchMission">
    <Sequence name="Mission" memory="false">
      <UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>
      <ChooseStrategy planner="{planner}" strategy="nested"/>
      <Selector name="SafetyThenSearch" memory="false">
        <Sequence name="LinkLoss" memory="false">
          <LinkLost state="{state}" status="{status}"/>
          <SurfaceAndHold state="{state}" course="{course}"/>
        </Sequence>
        <Sequence name="VehicleNotAccepting" memory="false">
          <VehicleNotAccepting state="{state}" status="{status}"/>
          <HoldStill state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <Sequence name="CommandsRefused" memory="false">
          <CommandsRefused state="{state}" status="{status}"/>
          <SurfaceAndAbort state="{state}" status="{status}" course="{course}"/>
        </Sequence>
        <Sequence name="NotFollowing" memory="false">
          <VehicleNotFollowing state="{state}" status="{status}" course="{course}"/>
          <SurfaceAndAbort state="{state}" status="{status}" course="{course}"/>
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
        <Selector name="NestedSearch" memory="false">
          <FlyNestedLawnmower state="{state}" planner="{planner}" course="{course}"/>
          <FlyDynamicLawnmowers state="{state}" planner="{planner}" course="{course}"/>
          <FlySpiralWithProfiles state="{state}" planner="{planner}" course="{course}"/>
        </Selector>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
