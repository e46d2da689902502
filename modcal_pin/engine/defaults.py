"""The identification's default tolerances and threshold, apart from the code that uses them: the
command line's help states them without importing numpy or Pinocchio."""

DEFAULT_TOLERANCE_M = 5e-3  # 5 mm per translation component
DEFAULT_TOLERANCE_RAD = 2e-2  # 20 mrad per rotation component
DEFAULT_MAX_STD = 0.02  # directions determined no better than this (m or rad) stay at nominal
# the same for contacts: their tool point and planes are judged too, and a direction a touch set
# sees only far worse than its noise (tens of micrometres) would bend the robot to follow it
CONTACT_MAX_STD = 1e-3
