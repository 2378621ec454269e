<?xml version="1.0"?>
<!-- cueing-bench: initial condition for a320_thrust_change.xml (cruise, 10000 ft, 250 kt true) -->
<initialize name="a320_cruise_init">
  <vt unit="KTS">        250.0  </vt>
  <latitude unit="DEG">   52.3  </latitude>
  <longitude unit="DEG">  10.5  </longitude>
  <psi unit="DEG">         90.0  </psi>
  <altitude unit="FT">  10000.0  </altitude>
  <gamma unit="DEG">       0.0  </gamma>
  <running>               -1    </running>
</initialize>
