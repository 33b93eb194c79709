# Two real (or externally started) PX4 vehicles on their default offboard UDP ports, signed links.
# Targets given as lat/lon/alt; the end action leaves them in AUTO.LOITER.
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
cruise_alt_m: 1.0
policy: fleet-n2-scripted  # no trained model for 2 agents ("auto" would refuse the mission)
end_action: hover
signing_key: keys/fleet.key
vehicles:
  - name: alpha
    system_id: 1
    connection: udpin:0.0.0.0:14540
    target: {lat_lon_alt: [47.3977690, 8.5456205, 489.0]}
  - name: bravo
    system_id: 2
    connection: udpin:0.0.0.0:14541
    target: {ned_m: [3.0, -2.0]}
