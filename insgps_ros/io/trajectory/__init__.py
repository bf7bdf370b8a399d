"""Trajectory CSV files: the one layout shared by outputs and reference trajectories (DESIGN.md)."""
