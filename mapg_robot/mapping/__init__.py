"""Mapping: odometry front ends (KISS-ICP), pose graph (GTSAM iSAM2), scene-graph fusion."""
