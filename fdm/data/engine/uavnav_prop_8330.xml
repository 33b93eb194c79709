<?xml version="1.0"?>
<!-- uavnav: 8.3 in x 3.0 in two-blade prop (pitch/diameter 0.36). Thrust and power coefficients
     against advance ratio J from simple blade-element trends for low-pitch props: static C_T 0.095
     and C_P 0.036, thrust vanishing near J = 0.45. Ixx is blade plus motor bell. -->
<propeller name="uavnav_prop_8330" version="1.1">
  <ixx unit="KG*M2">3.0e-5</ixx>
  <diameter unit="IN">8.3</diameter>
  <numblades>2</numblades>
  <constspeed>0</constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
      -0.20  0.1010
       0.00  0.0950
       0.05  0.0915
       0.10  0.0870
       0.15  0.0810
       0.20  0.0735
       0.25  0.0645
       0.30  0.0530
       0.35  0.0390
       0.40  0.0220
       0.45  0.0000
       0.55 -0.0300
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
      -0.20  0.0380
       0.00  0.0360
       0.05  0.0355
       0.10  0.0345
       0.15  0.0330
       0.20  0.0308
       0.25  0.0280
       0.30  0.0245
       0.35  0.0200
       0.40  0.0150
       0.45  0.0095
       0.55  0.0010
    </tableData>
  </table>
</propeller>
