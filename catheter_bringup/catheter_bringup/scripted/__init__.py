"""The scripted clinician of the demo: a planned pose per target, steered closed loop."""
