"""Pose estimates from a weighted particle set."""
