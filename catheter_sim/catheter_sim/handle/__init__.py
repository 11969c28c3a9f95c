"""The simulated handle: sim_node and the rack dynamics it runs (its physics backend is ``physics/``)."""
