"""Task scenes: the scene files, their lumens, scoring of rings and branches, markers, task_node."""
