"""excavator-workbench: time–energy optimal, jerk-limited excavator trajectories."""
