"""Mapping: odometry, loop closure, map building, alignment between inspections, map quality."""
