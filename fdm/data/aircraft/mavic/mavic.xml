<?xml version="1.0"?>
<!--
  uavnav Mavic Pro-class quadcopter, written for uavnav from published figures:
  0.734 kg take-off mass, 335 mm motor-to-motor diagonal, four BLDC motors with 8.3 in two-blade
  props on a 3S (11.4 V) pack, about 35 deg maximum tilt and about 18 m/s top horizontal speed.
  Inertias are estimates (motors and props as point masses on the arms plus a box-shaped body).
  Frames: JSBSim structural frame (x aft, y right, z up), metres.
  The attitude/altitude autopilot is the shared system file uavnav_autopilot.xml (fdm/data/systems).
-->
<fdm_config name="mavic" version="2.0" release="BETA">
  <fileheader>
    <author>uavnav</author>
    <description>Mavic Pro-class quadcopter for the uavnav fleet</description>
  </fileheader>

  <metrics>
    <!-- The reference area is the horizontal drag area CdA (0.0254 m^2): 35 deg tilt balances drag
         at 18 m/s, since W tan(35 deg) = 0.5 rho CdA v^2. -->
    <wingarea unit="M2">0.0254</wingarea>
    <wingspan unit="M">0.335</wingspan>
    <chord unit="M">0.2</chord>
    <location name="AERORP" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="EYEPOINT" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="VRP" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </metrics>

  <mass_balance>
    <emptywt unit="KG">0.734</emptywt>
    <location name="CG" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <ixx unit="KG*M2">0.0030</ixx>
    <iyy unit="KG*M2">0.0035</iyy>
    <izz unit="KG*M2">0.0055</izz>
  </mass_balance>

  <ground_reactions>
    <!-- Four landing feet 6 cm below the CG; the spring carries the weight with ~1 mm
         deflection and is damped close to critical so the vehicle rests without bouncing. -->
    <contact type="BOGEY" name="foot_front_left">
      <location unit="M"><x>-0.09</x><y>-0.09</y><z>-0.06</z></location>
      <static_friction>0.9</static_friction>
      <dynamic_friction>0.6</dynamic_friction>
      <rolling_friction>0.6</rolling_friction>
      <spring_coeff unit="N/M">1500</spring_coeff>
      <damping_coeff unit="N/M/SEC">30</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="foot_front_right">
      <location unit="M"><x>-0.09</x><y>0.09</y><z>-0.06</z></location>
      <static_friction>0.9</static_friction>
      <dynamic_friction>0.6</dynamic_friction>
      <rolling_friction>0.6</rolling_friction>
      <spring_coeff unit="N/M">1500</spring_coeff>
      <damping_coeff unit="N/M/SEC">30</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="foot_aft_left">
      <location unit="M"><x>0.09</x><y>-0.09</y><z>-0.06</z></location>
      <static_friction>0.9</static_friction>
      <dynamic_friction>0.6</dynamic_friction>
      <rolling_friction>0.6</rolling_friction>
      <spring_coeff unit="N/M">1500</spring_coeff>
      <damping_coeff unit="N/M/SEC">30</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="foot_aft_right">
      <location unit="M"><x>0.09</x><y>0.09</y><z>-0.06</z></location>
      <static_friction>0.9</static_friction>
      <dynamic_friction>0.6</dynamic_friction>
      <rolling_friction>0.6</rolling_friction>
      <spring_coeff unit="N/M">1500</spring_coeff>
      <damping_coeff unit="N/M/SEC">30</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
  </ground_reactions>

  <propulsion>
    <!-- Motor order is the uavnav mixer order: front right, aft left, front left, aft right.
         Props 0 and 1 spin one way, 2 and 3 the other, so their reaction torques cancel in hover. -->
    <engine file="uavnav_mavic_motor" name="front_right">
      <thruster file="uavnav_prop_8330">
        <location unit="M"><x>-0.1184</x><y>0.1184</y><z>0.02</z></location>
        <orient unit="DEG"><roll>0</roll><pitch>90</pitch><yaw>0</yaw></orient>
        <sense>1</sense>
        <p_factor>0</p_factor>
      </thruster>
    </engine>
    <engine file="uavnav_mavic_motor" name="aft_left">
      <thruster file="uavnav_prop_8330">
        <location unit="M"><x>0.1184</x><y>-0.1184</y><z>0.02</z></location>
        <orient unit="DEG"><roll>0</roll><pitch>90</pitch><yaw>0</yaw></orient>
        <sense>1</sense>
        <p_factor>0</p_factor>
      </thruster>
    </engine>
    <engine file="uavnav_mavic_motor" name="front_left">
      <thruster file="uavnav_prop_8330">
        <location unit="M"><x>-0.1184</x><y>-0.1184</y><z>0.02</z></location>
        <orient unit="DEG"><roll>0</roll><pitch>90</pitch><yaw>0</yaw></orient>
        <sense>-1</sense>
        <p_factor>0</p_factor>
      </thruster>
    </engine>
    <engine file="uavnav_mavic_motor" name="aft_right">
      <thruster file="uavnav_prop_8330">
        <location unit="M"><x>0.1184</x><y>0.1184</y><z>0.02</z></location>
        <orient unit="DEG"><roll>0</roll><pitch>90</pitch><yaw>0</yaw></orient>
        <sense>-1</sense>
        <p_factor>0</p_factor>
      </thruster>
    </engine>
  </propulsion>

  <system file="uavnav_autopilot"/>

  <aerodynamics>
    <!-- Quadratic body-axis drag on the air-relative velocity (so wind and turbulence act):
         F = -1/2 rho CdA u |V| per axis; CdA 0.0254 m^2 (0.2734 ft^2) horizontally and
         0.05 m^2 (0.538 ft^2) vertically. Small rotational damping from the spinning props. -->
    <axis name="X">
      <function name="aero/force/x_drag">
        <product>
          <value>-0.5</value>
          <property>atmosphere/rho-slugs_ft3</property>
          <property>velocities/u-aero-fps</property>
          <property>velocities/vt-fps</property>
          <value>0.2734</value>
        </product>
      </function>
    </axis>
    <axis name="Y">
      <function name="aero/force/y_drag">
        <product>
          <value>-0.5</value>
          <property>atmosphere/rho-slugs_ft3</property>
          <property>velocities/v-aero-fps</property>
          <property>velocities/vt-fps</property>
          <value>0.2734</value>
        </product>
      </function>
    </axis>
    <axis name="Z">
      <function name="aero/force/z_drag">
        <product>
          <value>-0.5</value>
          <property>atmosphere/rho-slugs_ft3</property>
          <property>velocities/w-aero-fps</property>
          <property>velocities/vt-fps</property>
          <value>0.538</value>
        </product>
      </function>
    </axis>
    <axis name="ROLL">
      <function name="aero/moment/roll_damping">
        <product><value>-0.0005</value><property>velocities/p-aero-rad_sec</property></product>
      </function>
    </axis>
    <axis name="PITCH">
      <function name="aero/moment/pitch_damping">
        <product><value>-0.0005</value><property>velocities/q-aero-rad_sec</property></product>
      </function>
    </axis>
    <axis name="YAW">
      <function name="aero/moment/yaw_damping">
        <product><value>-0.0005</value><property>velocities/r-aero-rad_sec</property></product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
