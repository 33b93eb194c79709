# Gains and limits of the uavnav autopilot (fdm/data/systems/uavnav_autopilot.xml), in physical
# units: the rate loops output angular acceleration (rad/s^2), the climb loop vertical acceleration
# (m/s^2); fdm.airframes turns those into motor thrust for each airframe. Readable and settable at
# run time through Autopilot.params (the SITL endpoint maps its parameters onto these names).
max_tilt_rad: 0.61          # 35 deg
attitude_kp: 12.0           # 1/s: angle error -> Euler-angle rate
max_rate_rad_s: 6.0
max_yaw_rate_rad_s: 3.0
roll_rate_kp: 45.0          # rad/s^2 per rad/s
roll_rate_ki: 30.0
roll_rate_kd: 0.6
pitch_rate_kp: 45.0
pitch_rate_ki: 30.0
pitch_rate_kd: 0.6
yaw_rate_kp: 10.0          # measured: above ~12, steps of 1.5 rad/s and more go unstable
yaw_rate_ki: 15.0
altitude_kp: 2.0            # 1/s: altitude error -> climb rate
max_climb_rate_m_s: 2.0
climb_kp: 6.0               # m/s^2 per m/s
climb_ki: 4.0
land_speed_m_s: 0.5         # descent rate of LAND (Python side)
takeoff_tolerance_m: 0.05   # TAKEOFF becomes HOLD within this of the target altitude
brake_gain_per_s: 1.5       # HOLD and LAND in the air: deceleration (m/s^2) per m/s of ground speed (Python side)
brake_max_tilt_rad: 0.35    # 20 deg, the braking tilt's limit
