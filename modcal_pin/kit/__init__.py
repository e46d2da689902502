"""Module-level calibration: the errors of physical module and connector instances (a kit)."""
