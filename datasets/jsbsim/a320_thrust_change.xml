<?xml version="1.0" encoding="utf-8"?>
<!--
  cueing-bench: thrust changes of the shipped JSBSim A320 model, a small surge (fx) test.
  Trimmed cruise at 10000 ft and 250 kt, then both throttles to full, back to the trimmed
  setting, to idle, and back to the trimmed setting. Stick fixed (hands off), so speed
  changes excite the phugoid.
-->
<runscript xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    name="cueing-bench A320 full thrust, idle and back">
  <use aircraft="A320" initialize="a320_cruise_init"/>
  <run start="0.0" end="60.0" dt="0.0083333">
    <property value="0"> cuebench/throttle-trim </property>
    <event name="Trim">
      <condition> simulation/sim-time-sec gt 0.5 </condition>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="Remember the trimmed throttle">
      <condition> simulation/sim-time-sec ge 1.0 </condition>
      <set name="cuebench/throttle-trim">
        <function><property> fcs/throttle-cmd-norm[0] </property></function>
      </set>
    </event>
    <event name="Full thrust">
      <condition> simulation/sim-time-sec ge 5.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="1.0" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="1.0" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="Back to trim">
      <condition> simulation/sim-time-sec ge 20.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" action="FG_RAMP" tc="1.0">
        <function><property> cuebench/throttle-trim </property></function>
      </set>
      <set name="fcs/throttle-cmd-norm[1]" action="FG_RAMP" tc="1.0">
        <function><property> cuebench/throttle-trim </property></function>
      </set>
    </event>
    <event name="Idle">
      <condition> simulation/sim-time-sec ge 30.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="0.0" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="0.0" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="Back to trim again">
      <condition> simulation/sim-time-sec ge 45.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" action="FG_RAMP" tc="1.0">
        <function><property> cuebench/throttle-trim </property></function>
      </set>
      <set name="fcs/throttle-cmd-norm[1]" action="FG_RAMP" tc="1.0">
        <function><property> cuebench/throttle-trim </property></function>
      </set>
    </event>
  </run>
</runscript>
