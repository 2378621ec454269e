<?xml version="1.0" encoding="utf-8"?>
<!--
  cueing-bench: a rudder doublet of the shipped JSBSim Cessna 182 model, a lateral (fy) test.
  Trimmed cruise at 4000 ft and 110 kt, then rudder right (3.0-4.5 s) and left (4.5-6.0 s),
  released; the Dutch roll and the roll-off it leaves are flown stick-fixed (hands off) to
  16 s, before the slow spiral mode takes the bank much further.
-->
<runscript xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    name="cueing-bench C182 rudder doublet">
  <use aircraft="c182" initialize="c182_cruise_init"/>
  <run start="0.0" end="16.0" dt="0.0083333">
    <event name="Trim">
      <condition> simulation/sim-time-sec gt 0.5 </condition>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="Rudder right">
      <condition> simulation/sim-time-sec ge 3.0 </condition>
      <set name="fcs/rudder-cmd-norm" value="0.4" action="FG_RAMP" tc="0.3"/>
    </event>
    <event name="Rudder left">
      <condition> simulation/sim-time-sec ge 4.5 </condition>
      <set name="fcs/rudder-cmd-norm" value="-0.4" action="FG_RAMP" tc="0.6"/>
    </event>
    <event name="Rudder neutral">
      <condition> simulation/sim-time-sec ge 6.0 </condition>
      <set name="fcs/rudder-cmd-norm" value="0.0" action="FG_RAMP" tc="0.3"/>
    </event>
  </run>
</runscript>
