"""Simulator of the catheter handle: the racks alone, or the physical catheter in a vessel on MuJoCo (sim_node)."""
