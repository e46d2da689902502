"""What an identification of a robot found: the :class:`CalibrationResult`, in five parts."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..measurements.measurement_set import MeasurementSet
from ..robot.gravity import Payload
from ..robot.model import KinematicModel
from .compliance import JointCompliances
from .diagnostics import Combination, ErrorStats, Outlier
from .error_geometry import ErrorParameters
from .error_model import ErrorLayout
from .misfit import Misfit
from .observability import Observability
from .options import IdentifyOptions
from .registration import Registration


@dataclass(frozen=True, eq=False)
class RobotFit:
    """The robot found: the ``nominal`` and ``calibrated`` models, the error blocks (``layout``)
    with their ``parameters``, standard deviations ``std`` [m, rad] and ``identifiable`` flags, the
    combinations the data could not see (``unidentifiable``, in words) and the blocks' joint offsets
    as applied (``block_offsets``, over the full layout's blocks). Compliance parameters are
    rad/(N m) (m/N for prismatic joints); the calibrated model is the unloaded geometry, and
    ``payload`` the load the data were fitted with (rows with a ``payload_kg`` carry their own)."""

    nominal: KinematicModel
    calibrated: KinematicModel
    layout: ErrorLayout
    parameters: ErrorParameters
    std: np.ndarray
    identifiable: np.ndarray
    unidentifiable: tuple[Combination, ...]
    block_offsets: np.ndarray
    payload: Payload | None = None

    @property
    def n_parameters(self) -> int:
        return self.layout.size

    @property
    def compliances(self) -> JointCompliances | None:
        """The joint compliances of the calibration, a payload given in the first measured frame:
        every compliance the fit gave a value (some the data determine only together with other
        parameters: :attr:`identifiable`); a joint whose torque never changed in the data is left
        out (the fit gives it none). None when the layout has no compliance blocks."""
        mask = self.layout.is_compliance
        if not mask.any():
            return None
        names, values = np.array(self.layout.names), self.parameters.values
        kept = mask & (values != 0.0)
        return JointCompliances(
            {str(n).rsplit(".", 1)[0]: float(v) for n, v in zip(names[kept], values[kept])},
            self.nominal.frames[0],
        )

    def bent(self, data: MeasurementSet, payload: Payload | None = None) -> MeasurementSet:
        """``data`` at the joint values gravity bent them to with the identified compliances
        (``payload``: the load of rows without a ``payload_kg``; None: the fit's), what the
        calibrated model predicts from; ``data`` itself without compliances."""
        found = self.compliances
        if found is None:
            return data
        return found.deflected_data(self.nominal, data, payload or self.payload)


@dataclass(frozen=True, eq=False)
class RegistrationFit:
    """The device frame and marker offsets: ``fitted`` with the calibrated robot, ``before`` fitted
    alone to the nominal robot, the standard deviation of each registration parameter (``std``,
    by name), and what was known (``known_base``, ``known_marker``)."""

    fitted: Registration
    before: Registration
    std: dict
    known_base: bool
    known_marker: bool


@dataclass(frozen=True, eq=False)
class FitStatistics:
    """How well the data are explained and the parameters determined.

    ``before`` is the nominal robot after registration, ``before_raw`` with none, ``after`` the
    calibrated one; ``sigma_scale`` the a-posteriori variance factor's root; ``noise`` the noise
    levels (estimated or given); ``cost_shares`` the data's and the prior's; ``outliers`` the rows
    beyond the robust threshold. ``full_layout``: the robot and registration parameters, in the
    order of ``covariance`` (SI units); ``n_identifiable`` counts the registration's too, of
    ``n_equations``; ``singular_values`` of the identified problem. ``position_std_m`` (N,): the
    predicted position standard deviation at each calibration row (norm over the axes), for the
    measured points ``point_keys`` (``point_index``: each row's). ``observability``: the robot's
    O1-O5 and D over its identified directions (the poses counted are the distinct configurations).
    """

    before: ErrorStats
    before_raw: ErrorStats
    after: ErrorStats
    sigma_scale: float
    noise: dict
    cost_shares: dict
    outliers: tuple[Outlier, ...]
    full_layout: ErrorLayout
    covariance: np.ndarray
    n_identifiable: int
    n_equations: int
    singular_values: np.ndarray
    position_std_m: np.ndarray
    point_keys: tuple[str, ...]
    point_index: np.ndarray
    observability: Observability

    def position_std_summary(self) -> dict:
        """Per measured point: RMS and max over the calibration rows of the predicted position
        standard deviation [m] (the norm over the three axes)."""
        out = {}
        for k, key in enumerate(self.point_keys):
            std = self.position_std_m[self.point_index == k]
            out[key] = {"rms_m": float(np.sqrt(np.mean(std**2))), "max_m": float(std.max())}
        return out


@dataclass(frozen=True, eq=False)
class Convergence:
    """How the iterations went: their number, whether they converged and why they stopped, the
    step norms and costs of each, and the identification's time [s]."""

    iterations: int
    converged: bool
    stop_reason: str
    step_norms: tuple[float, ...]
    costs: tuple[float, ...]
    time_s: float


@dataclass(frozen=True, eq=False)
class Validation:
    """Whether the fit is a calibration (``misfit``: residuals against the noise, corrections
    against the tolerances) and what looked doubtful (``warnings``: limits grazed, low
    redundancy, directions left at nominal)."""

    misfit: Misfit
    warnings: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Everything an identification found, for data of ``measure`` with ``options``: the robot
    (``fit.calibrated`` is the identified robot), the registration, the statistics, the
    convergence and the validation."""

    measure: str
    options: IdentifyOptions
    fit: RobotFit
    registration: RegistrationFit
    statistics: FitStatistics
    convergence: Convergence
    validation: Validation
