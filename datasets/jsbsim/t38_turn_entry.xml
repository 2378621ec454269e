<?xml version="1.0" encoding="utf-8"?>
<!--
  cueing-bench: a turn entry of the shipped JSBSim T-38 model, a lateral (fy) and heave test.
  Trimmed cruise at 15000 ft and 300 kt, then a roll into a 60 deg bank on aileron alone
  (no rudder: the sideslip of adverse yaw and roll-yaw coupling is the lateral cue), a pull
  that loads the turn to about 1.5 g, and a roll-out to wings level, again without rudder.
-->
<runscript xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    name="cueing-bench T-38 turn entry and roll-out">
  <use aircraft="T38" initialize="t38_cruise_init"/>
  <run start="0.0" end="35.0" dt="0.0083333">
    <event name="Trim">
      <condition> simulation/sim-time-sec gt 0.5 </condition>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="Roll in">
      <condition> simulation/sim-time-sec ge 3.0 </condition>
      <set name="fcs/aileron-cmd-norm" value="0.3" action="FG_RAMP" tc="0.5"/>
    </event>
    <event name="Stop roll, pull">
      <condition> simulation/sim-time-sec ge 4.5 </condition>
      <set name="fcs/aileron-cmd-norm" value="0.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/elevator-cmd-norm" value="-0.1" action="FG_RAMP" tc="1.5"/>
    </event>
    <event name="Roll out">
      <condition> simulation/sim-time-sec ge 20.0 </condition>
      <set name="fcs/aileron-cmd-norm" value="-0.3" action="FG_RAMP" tc="0.5"/>
    </event>
    <event name="Stop roll-out, release">
      <condition> simulation/sim-time-sec ge 21.2 </condition>
      <set name="fcs/aileron-cmd-norm" value="0.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/elevator-cmd-norm" value="0.0" action="FG_RAMP" tc="1.5"/>
    </event>
  </run>
</runscript>
