<?xml version="1.0" encoding="UTF-8"?>
<!--
  The safety guards every mission tree includes (<include path="safety.xml"/> and
  <SubTree ID="Safety" .../>): edit them here, once, for every tree.

  A Selector without memory of guards, each a Sequence without memory: a condition, then the
  action that answers it. Every guard is re-checked every tick, top first; the first that holds
  preempts everything below it (and the search), and when it lets go the search resumes where it
  stopped. The subtree FAILS when no guard holds, so the tree goes on to the search.

  Ports (remapped by the <SubTree> tag): {state} the vehicle state, {status} the safety status
  (limits from the mission's [safety] table), {course} the desired course the guards write.
-->
<root BTCPP_format="4">
  <BehaviorTree ID="Safety">
    <Selector name="SafetyGuards" memory="false">
      <Sequence name="VehicleEmergency" memory="false">
        <VehicleEmergency state="{state}" status="{status}"/>
        <SurfaceAndAbort state="{state}" status="{status}" course="{course}"/>
      </Sequence>
      <Sequence name="LinkLoss" memory="false">
        <LinkLost state="{state}" status="{status}"/>
        <SurfaceAndHold state="{state}" status="{status}" course="{course}"/>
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
        <RiseToSafeDepth state="{state}" status="{status}" course="{course}"/>
      </Sequence>
      <Sequence name="BatteryReserve" memory="false">
        <BatteryBelowReserve state="{state}" status="{status}"/>
        <ReturnToRecovery state="{state}" status="{status}" reason="battery" course="{course}"/>
      </Sequence>
      <Sequence name="StayInRegion" memory="false">
        <OutsideRegion state="{state}" status="{status}"/>
        <ReenterRegion state="{state}" status="{status}" course="{course}"/>
      </Sequence>
      <Sequence name="Timeout" memory="false">
        <MissionTimedOut state="{state}" status="{status}"/>
        <ReturnToRecovery state="{state}" status="{status}" reason="timeout" course="{course}"/>
      </Sequence>
      <Sequence name="GpsFix" memory="false">
        <GpsFixDue state="{state}" status="{status}"/>
        <SurfaceForFix state="{state}" status="{status}" course="{course}"/>
      </Sequence>
    </Selector>
  </BehaviorTree>
</root>
