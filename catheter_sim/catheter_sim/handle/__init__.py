"""The simulated handle: sim_node and the rack dynamics it runs (no physics of the catheter)."""
