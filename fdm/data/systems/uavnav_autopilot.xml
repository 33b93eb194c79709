<?xml version="1.0"?>
<!--
  uavnav attitude/altitude autopilot, shared by every uavnav airframe and run by JSBSim's FCS at
  the physics rate (so a fleet costs no Python per physics tick; see docs/fdm.md).

  Cascade: attitude (P) -> body rate (PID) -> normalised angular acceleration -> mixer.
  Vertical: altitude (P) -> climb rate (PI) -> collective thrust, or a direct collective.
  Thrust units are "thrust-norm": a fraction of one motor's maximum thrust; the ESC command is its
  square root, since a propeller's thrust grows with the square of its speed and the BLDC motor's
  speed with its voltage.
  Mixer priorities: roll and pitch, then collective, then yaw. When a motor saturates, the roll and
  pitch part is kept and the collective is moved (the roll/pitch part is scaled down only if it
  alone spans more than the full range): attitude priority over thrust. Yaw gets what room is
  left, so a large yaw command can neither tilt the vehicle nor change its thrust. Integrators
  hold while the mixer saturates (anti-windup) and reset while ap/integrator-reset is negative
  (on the ground, disarmed).

  Inputs (set by fdm.autopilot): ap/armed, ap/roll-cmd-rad, ap/pitch-cmd-rad, ap/yaw-rate-cmd-rps,
  ap/vertical-mode (0 collective, 1 climb rate, 2 altitude), ap/thrust-cmd-norm,
  ap/climb-rate-cmd-mps, ap/alt-target-m, ap/integrator-reset.
  Airframe constants and gains (ap/airframe/*, ap/mix/*, ap/gains/*) are set at load from the
  airframe YAML and can be changed at run time.
-->
<system name="uavnav_autopilot">
  <property value="0">ap/armed</property>
  <property value="0">ap/roll-cmd-rad</property>
  <property value="0">ap/pitch-cmd-rad</property>
  <property value="0">ap/yaw-rate-cmd-rps</property>
  <property value="1">ap/vertical-mode</property>
  <property value="0">ap/thrust-cmd-norm</property>
  <property value="0">ap/climb-rate-cmd-mps</property>
  <property value="0">ap/alt-target-m</property>
  <property value="-1">ap/integrator-reset</property>

  <property value="0.45">ap/airframe/hover-thrust-norm</property>
  <property value="0.03">ap/airframe/idle-thrust-norm</property>
  <property value="0.04">ap/airframe/thrust-per-accel</property>
  <property value="0.0015">ap/airframe/roll-unit-per-accel</property>
  <property value="0.0015">ap/airframe/pitch-unit-per-accel</property>
  <property value="0.02">ap/airframe/yaw-unit-per-accel</property>
  <property value="1">ap/mix/m0-roll</property>
  <property value="1">ap/mix/m0-pitch</property>
  <property value="1">ap/mix/m0-yaw</property>
  <property value="1">ap/mix/m1-roll</property>
  <property value="1">ap/mix/m1-pitch</property>
  <property value="1">ap/mix/m1-yaw</property>
  <property value="1">ap/mix/m2-roll</property>
  <property value="1">ap/mix/m2-pitch</property>
  <property value="1">ap/mix/m2-yaw</property>
  <property value="1">ap/mix/m3-roll</property>
  <property value="1">ap/mix/m3-pitch</property>
  <property value="1">ap/mix/m3-yaw</property>

  <property value="0.61">ap/gains/max-tilt-rad</property>
  <property value="10">ap/gains/attitude-kp</property>
  <property value="6">ap/gains/max-rate-rps</property>
  <property value="3">ap/gains/max-yaw-rate-rps</property>
  <property value="40">ap/gains/roll-rate-kp</property>
  <property value="20">ap/gains/roll-rate-ki</property>
  <property value="0.5">ap/gains/roll-rate-kd</property>
  <property value="40">ap/gains/pitch-rate-kp</property>
  <property value="20">ap/gains/pitch-rate-ki</property>
  <property value="0.5">ap/gains/pitch-rate-kd</property>
  <property value="12">ap/gains/yaw-rate-kp</property>
  <property value="4">ap/gains/yaw-rate-ki</property>
  <property value="1.5">ap/gains/altitude-kp</property>
  <property value="2.0">ap/gains/max-climb-rate-mps</property>
  <property value="5">ap/gains/climb-kp</property>
  <property value="3">ap/gains/climb-ki</property>

  <channel name="ap_attitude">
    <fcs_function name="ap/roll-target-rad">
      <function>
        <max>
          <product><value>-1</value><property>ap/gains/max-tilt-rad</property></product>
          <min><property>ap/roll-cmd-rad</property><property>ap/gains/max-tilt-rad</property></min>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="ap/pitch-target-rad">
      <function>
        <max>
          <product><value>-1</value><property>ap/gains/max-tilt-rad</property></product>
          <min><property>ap/pitch-cmd-rad</property><property>ap/gains/max-tilt-rad</property></min>
        </max>
      </function>
    </fcs_function>
    <!-- Euler-angle rates wanted: P on the angle error; yaw rate as commanded (clipped). -->
    <fcs_function name="ap/phi-dot-cmd">
      <function>
        <product>
          <property>ap/gains/attitude-kp</property>
          <difference><property>ap/roll-target-rad</property><property>attitude/phi-rad</property></difference>
        </product>
      </function>
    </fcs_function>
    <fcs_function name="ap/theta-dot-cmd">
      <function>
        <product>
          <property>ap/gains/attitude-kp</property>
          <difference><property>ap/pitch-target-rad</property><property>attitude/theta-rad</property></difference>
        </product>
      </function>
    </fcs_function>
    <fcs_function name="ap/psi-dot-cmd">
      <function>
        <max>
          <product><value>-1</value><property>ap/gains/max-yaw-rate-rps</property></product>
          <min><property>ap/yaw-rate-cmd-rps</property><property>ap/gains/max-yaw-rate-rps</property></min>
        </max>
      </function>
    </fcs_function>
    <!-- Euler rates to body rates: p = phi' - psi' sin(theta),
         q = theta' cos(phi) + psi' sin(phi) cos(theta), r = -theta' sin(phi) + psi' cos(phi) cos(theta). -->
    <fcs_function name="ap/p-cmd-rps">
      <function>
        <max>
          <product><value>-1</value><property>ap/gains/max-rate-rps</property></product>
          <min>
            <property>ap/gains/max-rate-rps</property>
            <difference>
              <property>ap/phi-dot-cmd</property>
              <product><property>ap/psi-dot-cmd</property><sin><property>attitude/theta-rad</property></sin></product>
            </difference>
          </min>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="ap/q-cmd-rps">
      <function>
        <max>
          <product><value>-1</value><property>ap/gains/max-rate-rps</property></product>
          <min>
            <property>ap/gains/max-rate-rps</property>
            <sum>
              <product><property>ap/theta-dot-cmd</property><cos><property>attitude/phi-rad</property></cos></product>
              <product>
                <property>ap/psi-dot-cmd</property>
                <sin><property>attitude/phi-rad</property></sin>
                <cos><property>attitude/theta-rad</property></cos>
              </product>
            </sum>
          </min>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="ap/r-cmd-rps">
      <function>
        <difference>
          <product>
            <property>ap/psi-dot-cmd</property>
            <cos><property>attitude/phi-rad</property></cos>
            <cos><property>attitude/theta-rad</property></cos>
          </product>
          <product><property>ap/theta-dot-cmd</property><sin><property>attitude/phi-rad</property></sin></product>
        </difference>
      </function>
    </fcs_function>
  </channel>

  <channel name="ap_rates">
    <summer name="ap/p-error">
      <input>ap/p-cmd-rps</input>
      <input>-velocities/p-rad_sec</input>
    </summer>
    <summer name="ap/q-error">
      <input>ap/q-cmd-rps</input>
      <input>-velocities/q-rad_sec</input>
    </summer>
    <summer name="ap/r-error">
      <input>ap/r-cmd-rps</input>
      <input>-velocities/r-rad_sec</input>
    </summer>
    <pid name="ap/roll-accel-cmd">
      <input>ap/p-error</input>
      <kp>ap/gains/roll-rate-kp</kp>
      <ki>ap/gains/roll-rate-ki</ki>
      <kd>ap/gains/roll-rate-kd</kd>
      <trigger>ap/integrator-trigger</trigger>
    </pid>
    <pid name="ap/pitch-accel-cmd">
      <input>ap/q-error</input>
      <kp>ap/gains/pitch-rate-kp</kp>
      <ki>ap/gains/pitch-rate-ki</ki>
      <kd>ap/gains/pitch-rate-kd</kd>
      <trigger>ap/integrator-trigger</trigger>
    </pid>
    <pid name="ap/yaw-accel-cmd">
      <input>ap/r-error</input>
      <kp>ap/gains/yaw-rate-kp</kp>
      <ki>ap/gains/yaw-rate-ki</ki>
      <trigger>ap/integrator-trigger</trigger>
    </pid>
    <pure_gain name="ap/roll-unit">
      <input>ap/roll-accel-cmd</input>
      <gain>ap/airframe/roll-unit-per-accel</gain>
    </pure_gain>
    <pure_gain name="ap/pitch-unit">
      <input>ap/pitch-accel-cmd</input>
      <gain>ap/airframe/pitch-unit-per-accel</gain>
    </pure_gain>
    <pure_gain name="ap/yaw-unit">
      <input>ap/yaw-accel-cmd</input>
      <gain>ap/airframe/yaw-unit-per-accel</gain>
    </pure_gain>
  </channel>

  <channel name="ap_vertical">
    <fcs_function name="ap/climb-target-mps">
      <function>
        <ifthen>
          <eq><property>ap/vertical-mode</property><value>2</value></eq>
          <max>
            <product><value>-1</value><property>ap/gains/max-climb-rate-mps</property></product>
            <min>
              <property>ap/gains/max-climb-rate-mps</property>
              <product>
                <property>ap/gains/altitude-kp</property>
                <difference>
                  <property>ap/alt-target-m</property>
                  <product><property>position/h-agl-ft</property><value>0.3048</value></product>
                </difference>
              </product>
            </min>
          </max>
          <property>ap/climb-rate-cmd-mps</property>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="ap/climb-error">
      <function>
        <difference>
          <property>ap/climb-target-mps</property>
          <product><property>velocities/h-dot-fps</property><value>0.3048</value></product>
        </difference>
      </function>
    </fcs_function>
    <pid name="ap/vertical-accel-cmd">
      <input>ap/climb-error</input>
      <kp>ap/gains/climb-kp</kp>
      <ki>ap/gains/climb-ki</ki>
      <trigger>ap/integrator-trigger</trigger>
    </pid>
    <!-- Hover thrust plus the commanded vertical acceleration, divided by the tilt so the vertical
         component holds while the vehicle leans. -->
    <fcs_function name="ap/collective-norm">
      <function>
        <ifthen>
          <eq><property>ap/vertical-mode</property><value>0</value></eq>
          <property>ap/thrust-cmd-norm</property>
          <quotient>
            <sum>
              <property>ap/airframe/hover-thrust-norm</property>
              <product><property>ap/vertical-accel-cmd</property><property>ap/airframe/thrust-per-accel</property></product>
            </sum>
            <max>
              <value>0.6</value>
              <product>
                <cos><property>attitude/phi-rad</property></cos>
                <cos><property>attitude/theta-rad</property></cos>
              </product>
            </max>
          </quotient>
        </ifthen>
      </function>
      <clipto><min>0</min><max>1</max></clipto>
    </fcs_function>
  </channel>

  <channel name="ap_mixer">
    <!-- Roll and pitch first: their differential part d_i, its spread, and the collective moved
         so that every motor stays within [idle, 1] with it kept (scaled only if it alone spans
         more than the range). -->
    <fcs_function name="ap/d0">
      <function>
        <sum><product><property>ap/mix/m0-roll</property><property>ap/roll-unit</property></product><product><property>ap/mix/m0-pitch</property><property>ap/pitch-unit</property></product></sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/d1">
      <function>
        <sum><product><property>ap/mix/m1-roll</property><property>ap/roll-unit</property></product><product><property>ap/mix/m1-pitch</property><property>ap/pitch-unit</property></product></sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/d2">
      <function>
        <sum><product><property>ap/mix/m2-roll</property><property>ap/roll-unit</property></product><product><property>ap/mix/m2-pitch</property><property>ap/pitch-unit</property></product></sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/d3">
      <function>
        <sum><product><property>ap/mix/m3-roll</property><property>ap/roll-unit</property></product><product><property>ap/mix/m3-pitch</property><property>ap/pitch-unit</property></product></sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/d-max">
      <function>
        <max><property>ap/d0</property><property>ap/d1</property><property>ap/d2</property><property>ap/d3</property></max>
      </function>
    </fcs_function>
    <fcs_function name="ap/d-min">
      <function>
        <min><property>ap/d0</property><property>ap/d1</property><property>ap/d2</property><property>ap/d3</property></min>
      </function>
    </fcs_function>
    <fcs_function name="ap/d-scale">
      <function>
        <min><value>1</value><quotient><difference><value>1</value><property>ap/airframe/idle-thrust-norm</property></difference><max><value>1e-6</value><difference><property>ap/d-max</property><property>ap/d-min</property></difference></max></quotient></min>
      </function>
    </fcs_function>
    <fcs_function name="ap/collective-mixed">
      <function>
        <max><difference><property>ap/airframe/idle-thrust-norm</property><product><property>ap/d-scale</property><property>ap/d-min</property></product></difference><min><property>ap/collective-norm</property><difference><value>1</value><product><property>ap/d-scale</property><property>ap/d-max</property></product></difference></min></max>
      </function>
    </fcs_function>
    <!-- Yaw last: each motor's thrust with roll, pitch and collective (b_i), and the yaw command
         clipped to the room the motors have left, up for the motors the yaw command speeds up and
         down for the others (m_i-yaw is +1 or -1). -->
    <fcs_function name="ap/b0">
      <function>
        <sum><property>ap/collective-mixed</property><product><property>ap/d-scale</property><property>ap/d0</property></product></sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/b1">
      <function>
        <sum><property>ap/collective-mixed</property><product><property>ap/d-scale</property><property>ap/d1</property></product></sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/b2">
      <function>
        <sum><property>ap/collective-mixed</property><product><property>ap/d-scale</property><property>ap/d2</property></product></sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/b3">
      <function>
        <sum><property>ap/collective-mixed</property><product><property>ap/d-scale</property><property>ap/d3</property></product></sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/yaw-room-up">
      <function>
        <max><value>0</value><min><ifthen><gt><property>ap/mix/m0-yaw</property><value>0</value></gt><difference><value>1</value><property>ap/b0</property></difference><difference><property>ap/b0</property><property>ap/airframe/idle-thrust-norm</property></difference></ifthen><ifthen><gt><property>ap/mix/m1-yaw</property><value>0</value></gt><difference><value>1</value><property>ap/b1</property></difference><difference><property>ap/b1</property><property>ap/airframe/idle-thrust-norm</property></difference></ifthen><ifthen><gt><property>ap/mix/m2-yaw</property><value>0</value></gt><difference><value>1</value><property>ap/b2</property></difference><difference><property>ap/b2</property><property>ap/airframe/idle-thrust-norm</property></difference></ifthen><ifthen><gt><property>ap/mix/m3-yaw</property><value>0</value></gt><difference><value>1</value><property>ap/b3</property></difference><difference><property>ap/b3</property><property>ap/airframe/idle-thrust-norm</property></difference></ifthen></min></max>
      </function>
    </fcs_function>
    <fcs_function name="ap/yaw-room-down">
      <function>
        <max><value>0</value><min><ifthen><gt><property>ap/mix/m0-yaw</property><value>0</value></gt><difference><property>ap/b0</property><property>ap/airframe/idle-thrust-norm</property></difference><difference><value>1</value><property>ap/b0</property></difference></ifthen><ifthen><gt><property>ap/mix/m1-yaw</property><value>0</value></gt><difference><property>ap/b1</property><property>ap/airframe/idle-thrust-norm</property></difference><difference><value>1</value><property>ap/b1</property></difference></ifthen><ifthen><gt><property>ap/mix/m2-yaw</property><value>0</value></gt><difference><property>ap/b2</property><property>ap/airframe/idle-thrust-norm</property></difference><difference><value>1</value><property>ap/b2</property></difference></ifthen><ifthen><gt><property>ap/mix/m3-yaw</property><value>0</value></gt><difference><property>ap/b3</property><property>ap/airframe/idle-thrust-norm</property></difference><difference><value>1</value><property>ap/b3</property></difference></ifthen></min></max>
      </function>
    </fcs_function>
    <fcs_function name="ap/yaw-mixed">
      <function>
        <max><product><value>-1</value><property>ap/yaw-room-down</property></product><min><property>ap/yaw-unit</property><property>ap/yaw-room-up</property></min></max>
      </function>
    </fcs_function>
    <!-- Integrator trigger: -1 resets (on the ground), 1 holds (mixer saturated), 0 integrates. -->
    <fcs_function name="ap/integrator-trigger">
      <function>
        <ifthen><lt><property>ap/integrator-reset</property><value>0</value></lt><value>-1</value><ifthen><or><lt><property>ap/d-scale</property><value>0.999999</value></lt><gt><abs><difference><property>ap/collective-mixed</property><property>ap/collective-norm</property></difference></abs><value>1e-6</value></gt><gt><abs><difference><property>ap/yaw-mixed</property><property>ap/yaw-unit</property></difference></abs><value>1e-6</value></gt></or><value>1</value><value>0</value></ifthen></ifthen>
      </function>
    </fcs_function>
    <fcs_function name="ap/esc0">
      <function>
        <product><property>ap/armed</property><sqrt><max><value>0</value><sum><property>ap/b0</property><product><property>ap/mix/m0-yaw</property><property>ap/yaw-mixed</property></product></sum></max></sqrt></product>
      </function>
      <clipto><min>0</min><max>1</max></clipto>
      <output>fcs/throttle-pos-norm[0]</output>
    </fcs_function>
    <fcs_function name="ap/esc1">
      <function>
        <product><property>ap/armed</property><sqrt><max><value>0</value><sum><property>ap/b1</property><product><property>ap/mix/m1-yaw</property><property>ap/yaw-mixed</property></product></sum></max></sqrt></product>
      </function>
      <clipto><min>0</min><max>1</max></clipto>
      <output>fcs/throttle-pos-norm[1]</output>
    </fcs_function>
    <fcs_function name="ap/esc2">
      <function>
        <product><property>ap/armed</property><sqrt><max><value>0</value><sum><property>ap/b2</property><product><property>ap/mix/m2-yaw</property><property>ap/yaw-mixed</property></product></sum></max></sqrt></product>
      </function>
      <clipto><min>0</min><max>1</max></clipto>
      <output>fcs/throttle-pos-norm[2]</output>
    </fcs_function>
    <fcs_function name="ap/esc3">
      <function>
        <product><property>ap/armed</property><sqrt><max><value>0</value><sum><property>ap/b3</property><product><property>ap/mix/m3-yaw</property><property>ap/yaw-mixed</property></product></sum></max></sqrt></product>
      </function>
      <clipto><min>0</min><max>1</max></clipto>
      <output>fcs/throttle-pos-norm[3]</output>
    </fcs_function>
  </channel>
</system>
