<?xml version="1.0"?>
<!-- cueing-bench: initial condition for f16_pullup_pushover.xml (cruise, 15000 ft, 400 kt) -->
<initialize name="f16_pullup_init">
  <vc unit="KTS">        400.0  </vc>
  <latitude unit="DEG">   52.3  </latitude>
  <longitude unit="DEG">  10.5  </longitude>
  <psi unit="DEG">         90.0  </psi>
  <altitude unit="FT">  15000.0  </altitude>
  <gamma unit="DEG">       0.0  </gamma>
  <running>               -1    </running>
</initialize>
