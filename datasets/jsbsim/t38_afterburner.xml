<?xml version="1.0" encoding="utf-8"?>
<!--
  cueing-bench: thrust changes of the shipped JSBSim T-38 model, a surge (fx) test. Trimmed
  cruise at 15000 ft and 300 kt, then both throttles to full afterburner, back to the trimmed
  setting, to idle, and back to the trimmed setting. Stick and rudder stay fixed (hands off),
  so speed changes excite the phugoid.
-->
<runscript xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    name="cueing-bench T-38 afterburner, idle and back">
  <use aircraft="T38" initialize="t38_cruise_init"/>
  <run start="0.0" end="50.0" dt="0.0083333">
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
    <event name="Full afterburner">
      <condition> simulation/sim-time-sec ge 5.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="1.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/throttle-cmd-norm[1]" value="1.0" action="FG_RAMP" tc="0.5"/>
    </event>
    <event name="Back to trim">
      <condition> simulation/sim-time-sec ge 15.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" action="FG_RAMP" tc="0.5">
        <function><property> cuebench/throttle-trim </property></function>
      </set>
      <set name="fcs/throttle-cmd-norm[1]" action="FG_RAMP" tc="0.5">
        <function><property> cuebench/throttle-trim </property></function>
      </set>
    </event>
    <event name="Idle">
      <condition> simulation/sim-time-sec ge 25.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="0.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/throttle-cmd-norm[1]" value="0.0" action="FG_RAMP" tc="0.5"/>
    </event>
    <event name="Back to trim again">
      <condition> simulation/sim-time-sec ge 35.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" action="FG_RAMP" tc="0.5">
        <function><property> cuebench/throttle-trim </property></function>
      </set>
      <set name="fcs/throttle-cmd-norm[1]" action="FG_RAMP" tc="0.5">
        <function><property> cuebench/throttle-trim </property></function>
      </set>
    </event>
  </run>
</runscript>
