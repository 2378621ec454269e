<?xml version="1.0"?>
<!-- cueing-bench: initial condition for t38_turn_entry.xml and t38_afterburner.xml (cruise, 15000 ft, 300 kt true) -->
<initialize name="t38_cruise_init">
  <vt unit="KTS">        300.0  </vt>
  <latitude unit="DEG">   52.3  </latitude>
  <longitude unit="DEG">  10.5  </longitude>
  <psi unit="DEG">         90.0  </psi>
  <altitude unit="FT">  15000.0  </altitude>
  <gamma unit="DEG">       0.0  </gamma>
  <running>               -1    </running>
</initialize>
