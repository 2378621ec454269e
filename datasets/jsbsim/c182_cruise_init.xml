<?xml version="1.0"?>
<!-- cueing-bench: initial condition for c182_rudder_doublet.xml (cruise, 4000 ft, 110 kt true) -->
<initialize name="c182_cruise_init">
  <vt unit="KTS">        110.0  </vt>
  <latitude unit="DEG">   52.3  </latitude>
  <longitude unit="DEG">  10.5  </longitude>
  <psi unit="DEG">         90.0  </psi>
  <altitude unit="FT">   4000.0  </altitude>
  <gamma unit="DEG">       0.0  </gamma>
  <running>               -1    </running>
</initialize>
