"""Scoring a session against its scene: rings threaded and branches entered (TaskTracker), the scene and catheter markers, task_node."""
