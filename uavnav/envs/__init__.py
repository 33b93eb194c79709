"""Multi-agent environments: the 2D particle world and the 3D JSBSim fleet world."""
