"""Task scenes: the scene files, scoring of rings and branches, markers, task_node."""
