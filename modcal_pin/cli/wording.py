"""Words of the command line: lengths in millimetres, library parameter names as flags."""

from __future__ import annotations

import re

from ..measurements.measurement_files import UNIT_KINDS


def millimetres(value: float) -> str:
    return f"{value * 1e3:.4f} mm"


# library messages name parameters; on the command line they are these flags
FLAGS = {
    "length_unit": "--units",
    "angle_unit": "--angle-units",
    "measure": "--measure",
    "damping": "--damping",
    "loss": "--loss",
    **{kind: f"--{kind.split('_')[0]}-units" for kind in UNIT_KINDS},
}  # --position-units
_PARAMETER = re.compile(r"\b(" + "|".join(FLAGS) + r')="([^"]*)"')


def in_flags(message: str) -> str:
    """A library message with its parameter settings (``length_unit="mm"``) as command-line
    flags."""
    return _PARAMETER.sub(lambda m: f"{FLAGS[m.group(1)]} {m.group(2)}", message)
