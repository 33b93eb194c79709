<?xml version="1.0"?>
<!-- uavnav: BLDC motor of a Mavic Pro-class quad on a 3S pack (11.4 V). Kv chosen so the 8.3 in
     prop turns about 8000 rpm at full throttle (about 4 N of static thrust per motor, thrust to
     weight about 2.3). -->
<brushless_dc_motor name="uavnav_mavic_motor">
  <velocityconstant>750</velocityconstant>
  <coilresistance>0.09</coilresistance>
  <noloadcurrent>0.4</noloadcurrent>
  <maxvolts>11.4</maxvolts>
</brushless_dc_motor>
