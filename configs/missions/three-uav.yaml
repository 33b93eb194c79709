# Three quadcopters cross the 10 m arena from south to north, each to its own target.
# `uavnav gcs --mission configs/missions/three-uav.yaml --sitl` flies it on a local SITL fleet.
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
cruise_alt_m: 1.0
policy: auto  # the shipped fleet-n3-safe-maddpg-latency; fleet-n3-scripted flies the scripted heading controller
control_hz: 10
reach_radius_m: 0.3
min_separation_m: 0.5
end_action: land
ekf: {gps_latency_s: 0.1}  # the SITL GPS delivers each fix 0.1 s after it was taken (fdm/data/fleet.yaml)
geofence: {half_width_m: 6.0, max_alt_m: 3.0}
vehicles:
  - {name: uav1, system_id: 1, connection: sitl, spawn_ned_m: [-3.0, -2.0], target: {ned_m: [3.0, -1.0]}}
  - {name: uav2, system_id: 2, connection: sitl, spawn_ned_m: [-3.0, 0.0], target: {ned_m: [3.0, 1.0]}}
  - {name: uav3, system_id: 3, connection: sitl, spawn_ned_m: [-3.0, 2.0], target: {ned_m: [1.0, 3.0]}}
sitl: {personality: ardupilot, speedup: 1.0, seed: 1}
