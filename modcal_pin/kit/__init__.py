"""Module-level calibration: the errors of physical module and connector instances (a kit)."""

DEFAULT_ACCURACY_M = 1e-4  # m: the accuracy an assembly must be predicted to by default (0.1 mm)
