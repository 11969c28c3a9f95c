"""What starts a graph: the one-command demo on the simulator and its figure, the scripted clinician, the task scoring."""
