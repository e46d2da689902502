"""Measurements: the values, their CSV files, column maps, joint values and consistency checks."""
