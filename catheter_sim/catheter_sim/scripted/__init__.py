"""The scripted operator of the demo: a planned pose per target, steered closed loop."""
