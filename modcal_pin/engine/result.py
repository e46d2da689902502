"""What an identification of a robot found: the :class:`CalibrationResult`."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..robot.model import KinematicModel
from .diagnostics import Combination, ErrorStats, Outlier
from .error_model import ErrorLayout, ErrorParameters
from .misfit import Misfit
from .observability import Observability
from .options import IdentifyOptions
from .registration import Registration


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Everything an identification found; ``calibrated`` is the identified robot.

    ``layout`` / ``parameters`` / ``std`` / ``identifiable``: the robot's error blocks; ``registration``
    the fitted device frame and markers (``registration_before``: fitted alone to the nominal
    robot); ``full_layout`` the robot and registration parameters, in the order of ``covariance``
    (SI units). ``before`` is the nominal robot after registration, ``before_raw`` with none;
    ``n_identifiable`` counts the registration's parameters too. ``outliers`` are rows beyond the
    robust threshold; ``warnings`` say what looked doubtful (limits grazed, low redundancy).
    ``position_std_m`` (N,): the predicted position standard deviation at each calibration row
    (norm over the axes; :func:`predicted_position_std` gives it at any configuration).
    ``observability``: the robot's O1-O5 and D at the final point, over its identified directions
    (:mod:`modcal_pin.engine.observability`; the poses counted are the distinct configurations).
    """

    nominal: KinematicModel
    calibrated: KinematicModel
    layout: ErrorLayout
    parameters: ErrorParameters
    std: np.ndarray
    identifiable: np.ndarray
    measure: str
    options: IdentifyOptions
    n_parameters: int
    n_identifiable: int
    n_equations: int
    singular_values: np.ndarray
    unidentifiable: tuple[Combination, ...]
    iterations: int
    converged: bool
    stop_reason: str
    step_norms: tuple[float, ...]
    costs: tuple[float, ...]
    time_s: float
    before: ErrorStats
    before_raw: ErrorStats
    after: ErrorStats
    sigma_scale: float
    registration: Registration
    registration_before: Registration
    registration_std: dict
    full_layout: ErrorLayout
    covariance: np.ndarray
    block_offsets: np.ndarray
    outliers: tuple[Outlier, ...]
    warnings: tuple[str, ...]
    known_base: bool
    known_marker: bool
    position_std_m: np.ndarray
    point_keys: tuple[str, ...]
    point_index: np.ndarray
    observability: Observability
    noise: dict = dataclasses.field(default_factory=dict)
    misfit: Misfit = Misfit(False, (), {})
    cost_shares: dict = dataclasses.field(default_factory=dict)

    def position_std_summary(self) -> dict:
        """Per measured point: RMS and max over the calibration rows of the predicted position
        standard deviation [m] (the norm over the three axes)."""
        out = {}
        for k, key in enumerate(self.point_keys):
            std = self.position_std_m[self.point_index == k]
            out[key] = {"rms_m": float(np.sqrt(np.mean(std**2))), "max_m": float(std.max())}
        return out
