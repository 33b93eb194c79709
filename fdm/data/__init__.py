"""Package data of the vehicle side: JSBSim aircraft and engine files, default vehicle configs."""
