"""Ground side: MAVLink links, autopilot conventions, EKF, missions, the orchestrator."""
