"""Vehicle side: JSBSim quadcopter model, autopilot, sensors, in-process fleet, MAVLink SITL endpoint."""
