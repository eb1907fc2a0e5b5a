<?xml version="1.0" encoding="UTF-8"?>
<!--
  Worked edit 3 (docs/editing-trees.md): the shipped safety guards plus one more, SensorWatch:
  when the plume sensor has given no valid reading for 120 s, go home (a search without its
  sensor only spends battery). The shipped guards keep their order and priority; the new one is
  checked after them. Included by sensor_watch.xml.
-->
<root BTCPP_format="4">
  <include path="../safety.xml"/>
  <BehaviorTree ID="SafetyWithSensorWatch">
    <Selector name="GuardsAndSensorWatch" memory="false">
      <SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>
      <Sequence name="SensorWatch" memory="false">
        <SensorSilent state="{state}" status="{status}" for_s="120"/>
        <ReturnToRecovery state="{state}" status="{status}" reason="sensor" course="{course}"/>
      </Sequence>
    </Selector>
  </BehaviorTree>
</root>
