# Five quadcopters from a line in the south to a spread of targets in the north.
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
cruise_alt_m: 1.0
policy: auto  # the shipped fleet-n5-safe-maddpg-latency; fleet-n5-scripted flies the scripted heading controller
control_hz: 10
reach_radius_m: 0.3
min_separation_m: 0.5
end_action: land
ekf: {gps_latency_s: 0.1}  # the SITL GPS delivers each fix 0.1 s after it was taken (fdm/data/fleet.yaml)
geofence: {half_width_m: 6.0, max_alt_m: 3.0}
vehicles:
  - {name: uav1, system_id: 1, connection: sitl, spawn_ned_m: [-3.5, -3.0], target: {ned_m: [2.5, -3.0]}}
  - {name: uav2, system_id: 2, connection: sitl, spawn_ned_m: [-3.5, -1.5], target: {ned_m: [3.5, -1.0]}}
  - {name: uav3, system_id: 3, connection: sitl, spawn_ned_m: [-3.5, 0.0], target: {ned_m: [2.0, 0.5]}}
  - {name: uav4, system_id: 4, connection: sitl, spawn_ned_m: [-3.5, 1.5], target: {ned_m: [3.5, 2.0]}}
  - {name: uav5, system_id: 5, connection: sitl, spawn_ned_m: [-3.5, 3.0], target: {ned_m: [2.0, 3.5]}}
sitl: {personality: ardupilot, speedup: 1.0, seed: 2}
