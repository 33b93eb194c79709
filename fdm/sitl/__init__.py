"""MAVLink SITL endpoints, one per simulated vehicle."""
