# uavnav airframes: the JSBSim model plus the figures the autopilot's mixer and normalisation need.
# Motor order is the mixer order of the model's <propulsion> section.
# x_fwd_m / y_right_m: motor position from the CG (forward, right); spin: +1 or -1 (the JSBSim
# propeller sense); max_thrust_n: thrust of one motor at full throttle (measured in JSBSim, climbing
# slowly; it sets the mixer's scale);
# torque_per_thrust_m: propeller reaction torque per newton of thrust (C_P D / (2 pi C_T));
# hover_thrust_norm: collective (fraction of max thrust) that hovers (measured in JSBSim);
# rest_height_m: CG height above ground when resting on the feet.
mavic:
  model: mavic            # fdm/data/aircraft/mavic/mavic.xml, written for uavnav
  mass_kg: 0.734
  inertia_kg_m2: [0.0030, 0.0035, 0.0055]
  max_thrust_n: 4.3
  torque_per_thrust_m: 0.0127
  hover_thrust_norm: 0.427
  idle_thrust_norm: 0.03
  rest_height_m: 0.06
  motors:
    - {x_fwd_m: 0.1184, y_right_m: 0.1184, spin: 1}
    - {x_fwd_m: -0.1184, y_right_m: -0.1184, spin: 1}
    - {x_fwd_m: 0.1184, y_right_m: -0.1184, spin: -1}
    - {x_fwd_m: -0.1184, y_right_m: 0.1184, spin: -1}
f450:
  model: jsbsim:F450      # the F450 bundled with the jsbsim package, flown by the uavnav autopilot
  mass_kg: 1.4
  inertia_kg_m2: [0.0190, 0.0190, 0.0252]
  max_thrust_n: 14.0
  torque_per_thrust_m: 0.0197
  hover_thrust_norm: 0.174
  idle_thrust_norm: 0.03
  rest_height_m: 0.1524
  motors:
    - {x_fwd_m: 0.1651, y_right_m: 0.1651, spin: 1}
    - {x_fwd_m: -0.1651, y_right_m: -0.1651, spin: 1}
    - {x_fwd_m: 0.1651, y_right_m: -0.1651, spin: -1}
    - {x_fwd_m: -0.1651, y_right_m: 0.1651, spin: -1}
