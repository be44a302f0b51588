"""Evaluation against ground truth: trajectories (evo), object maps, grounding."""
