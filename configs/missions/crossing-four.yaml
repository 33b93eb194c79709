# Four quadcopters swap corners: every path crosses the arena centre, so separation is earned.
# A demanding case for the policy and its safety layer; watch min_separation_m in summary.json.
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
cruise_alt_m: 1.0
policy: fleet-n4-scripted  # no shipped 3D model for 4 agents yet; "auto" would refuse the mission
control_hz: 10
reach_radius_m: 0.3
min_separation_m: 0.5
end_action: land
ekf: {gps_latency_s: 0.1}  # the SITL GPS delivers each fix 0.1 s after it was taken (fdm/data/fleet.yaml)
geofence: {half_width_m: 6.0, max_alt_m: 3.0}
timeouts: {reach_s: 60.0}
vehicles:
  - {name: ne, system_id: 1, connection: sitl, spawn_ned_m: [3.0, 3.0], target: {ned_m: [-3.0, -3.0]}}
  - {name: nw, system_id: 2, connection: sitl, spawn_ned_m: [3.0, -3.0], target: {ned_m: [-3.0, 3.0]}}
  - {name: sw, system_id: 3, connection: sitl, spawn_ned_m: [-3.0, -3.0], target: {ned_m: [3.0, 3.0]}}
  - {name: se, system_id: 4, connection: sitl, spawn_ned_m: [-3.0, 3.0], target: {ned_m: [3.0, -3.0]}}
sitl: {personality: ardupilot, speedup: 1.0, seed: 5}
