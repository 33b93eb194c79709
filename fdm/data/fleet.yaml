# Default configuration of fdm.Fleet (every key optional; these are the shipped values).
# Rates: physics >= telemetry >= control, each a divisor of the one above; the autopilot runs in
# JSBSim's FCS at the physics rate; GPS is sampled at gps_hz, a divisor of telemetry_hz.
airframe: mavic
physics_hz: 200.0
telemetry_hz: 20.0
control_hz: 10.0
home_lat_deg: 47.397742
home_lon_deg: 8.545594
home_alt_m: 488.0
collision_radius_m: 0.2      # two vehicles touch when their centres are closer than twice this
collision_crashes: false     # true: touching vehicles are marked crashed (motors stop)
crash_speed_m_s: 3.0
crash_tilt_rad: 1.2
flip_tilt_rad: 2.0
geofence_m: 1000.0
sensors_enabled: true        # false: no GPS fixes (IMU, baro, heading are computed when read)
sensors:
  gps_hz: 10.0
  gps_latency_s: 0.1
  gps_pos_noise_m: 0.3
  gps_alt_noise_m: 0.5
  gps_vel_noise_m_s: 0.05
  gyro_noise_rad_s: 0.003
  gyro_bias_walk_rad_s_sqrt_s: 0.0005
  accel_noise_m_s2: 0.05
  accel_bias_walk_m_s2_sqrt_s: 0.002
  baro_noise_m: 0.1
  baro_bias_walk_m_sqrt_s: 0.01
  mag_heading_noise_rad: 0.01
wind:
  north_m_s: 0.0
  east_m_s: 0.0
  down_m_s: 0.0
  turbulence: none           # none | milspec (JSBSim MIL-F-8785C / MIL-HDBK-1797 Dryden)
  turbulence_severity: 3     # JSBSim milspec probability-of-exceedance index, 1..7
  wind_at_6m_m_s: 3.0        # milspec reference wind speed at 20 ft
