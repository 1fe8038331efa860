"""baselines: the equivalent-links planner, the expert policy built on it, and peer methods."""
