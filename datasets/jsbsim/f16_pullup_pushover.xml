<?xml version="1.0" encoding="utf-8"?>
<!--
  cueing-bench: an aerobatic sequence for the shipped JSBSim F-16 model, written because no
  shipped script gives sustained heave above 2 g cleanly. Trimmed cruise at 15000 ft and
  400 kt, then a 5 g pull-up, a push-over to -1.2 g, a roll into a 50 deg bank, a partial
  roll-out and a loaded turn.
-->
<runscript xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    name="cueing-bench F-16 pull-up / push-over / roll / loaded turn">
  <use aircraft="f16" initialize="f16_pullup_init"/>
  <run start="0.0" end="45.0" dt="0.0083333">
    <event name="Engine and throttle">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="fcs/throttle-cmd-norm" value="0.85"/>
    </event>
    <event name="Trim">
      <condition> simulation/sim-time-sec gt 0.5 </condition>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="Pull-up">
      <condition> simulation/sim-time-sec ge 5.0 </condition>
      <set name="fcs/elevator-cmd-norm" value="-0.6" action="FG_RAMP" tc="0.6"/>
    </event>
    <event name="Push-over">
      <condition> simulation/sim-time-sec ge 8.5 </condition>
      <set name="fcs/elevator-cmd-norm" value="0.3" action="FG_RAMP" tc="0.6"/>
    </event>
    <event name="Neutral">
      <condition> simulation/sim-time-sec ge 10.5 </condition>
      <set name="fcs/elevator-cmd-norm" value="0.0" action="FG_RAMP" tc="0.8"/>
    </event>
    <event name="Roll into a 50 deg bank">
      <condition> simulation/sim-time-sec ge 15.0 </condition>
      <set name="fcs/aileron-cmd-norm" value="0.5" action="FG_RAMP" tc="0.3"/>
    </event>
    <event name="Stop roll">
      <condition> simulation/sim-time-sec ge 15.6 </condition>
      <set name="fcs/aileron-cmd-norm" value="0.0" action="FG_RAMP" tc="0.3"/>
    </event>
    <event name="Loaded turn">
      <condition> simulation/sim-time-sec ge 22.0 </condition>
      <set name="fcs/aileron-cmd-norm" value="-0.3" action="FG_RAMP" tc="0.3"/>
    </event>
    <event name="Hold bank, pull">
      <condition> simulation/sim-time-sec ge 23.0 </condition>
      <set name="fcs/aileron-cmd-norm" value="0.0" action="FG_RAMP" tc="0.3"/>
      <set name="fcs/elevator-cmd-norm" value="-0.35" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="Unload">
      <condition> simulation/sim-time-sec ge 35.0 </condition>
      <set name="fcs/elevator-cmd-norm" value="0.0" action="FG_RAMP" tc="1.0"/>
    </event>
  </run>
</runscript>
