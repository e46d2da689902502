"""The measurements in the view: measured and predicted points, the residual segments between them
(magnified, sorted by size against the noise), the highlighted row, and the RMS of what is drawn.

Points are in the robot's root frame: data measured in a device frame are brought back through the
registration given, and the predictions are the markers of that registration. A calibration with
joint compliances predicts from the joint values gravity bent the readings to (:mod:`.sag`); the
nominal robot, a geometric model, from the readings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.registration import Registration
from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MeasurementSet
from ..robot.model import KinematicModel
from .framing import half_diagonal, nice_floor
from .marks import residual_bound, residual_classes
from .options import ViewOptions


@dataclass(frozen=True, eq=False)
class DataMarks:
    """``points`` measured and ``predicted`` (N, 3) [m]; ``ends``: the predicted points plus the
    magnified residuals; ``classes`` (N,) by :func:`.marks.residual_classes`; RMS residual lengths
    of the nominal and of the calibrated robot [m] (None without one)."""

    points: np.ndarray
    predicted: np.ndarray
    ends: np.ndarray
    classes: np.ndarray
    bound_m: float
    bound_basis: str
    magnification: float
    max_residual_m: float | None
    rms_nominal_m: float | None
    rms_calibrated_m: float | None
    highlight: int | None

    @classmethod
    def empty(cls) -> DataMarks:
        none = np.zeros((0, 3))
        return cls(none, none, none, np.zeros(0, int), 0.0, "", 1.0, None, None, None, None)

    @property
    def counts(self) -> tuple[int, ...]:
        return tuple(int(np.sum(self.classes == k)) for k in range(3)) if len(self.points) else ()

    @property
    def highlight_residual_m(self) -> float | None:
        if self.highlight is None:
            return None
        return float(np.linalg.norm(self.points[self.highlight] - self.predicted[self.highlight]))


def measured_and_predicted(
    predictor: KinematicModel,
    data: MeasurementSet,
    registration: Registration | None,
    values: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Measured points and their predictions (N, 3), both in the robot's root frame, predicted at
    the chain-joint ``values`` (N, J) [rad, m] (None: the readings)."""
    poses = predictor.frame_placements(
        data_values(predictor, data) if values is None else values,
        data.frame_index_for(predictor.frames),
    )
    points = np.array(data.positions, dtype=float)
    if registration is None:
        return points, poses[:, :3, 3]
    to_root = np.linalg.inv(registration.base)
    keys, point_index = data.point_keys(predictor.frames)
    markers = registration.markers[registration.index_of(keys)[point_index]]
    return points @ to_root[:3, :3].T + to_root[:3, 3], (poses @ markers)[:, :3, 3]


def _rms(lengths: np.ndarray) -> float:
    return float(np.sqrt(np.mean(lengths**2)))


def data_marks(
    nominal: KinematicModel,
    calibrated: KinematicModel | None,
    data: MeasurementSet | None,
    options: ViewOptions,
    robot_points: np.ndarray,
    bent: np.ndarray | None = None,
) -> DataMarks:
    """The marks of ``data`` against the calibrated robot (else the nominal one), the calibrated
    one at the ``bent`` joint values (N, J) when its compliances bend the readings; the
    magnification as given, else one that makes the longest residual about a tenth of the
    scene."""
    if data is None:
        return DataMarks.empty()
    if calibrated is None:
        points, predicted = measured_and_predicted(nominal, data, options.registration)
    else:
        points, predicted = measured_and_predicted(calibrated, data, options.registration, bent)
    residuals = points - predicted
    lengths = np.linalg.norm(residuals, axis=1)
    max_residual = float(lengths.max())
    magnification = 1.0
    if options.magnification is not None:
        magnification = float(options.magnification)
    elif max_residual > 0:
        magnification = nice_floor(
            max(1.0, 0.1 * half_diagonal(np.vstack([robot_points, points])) / max_residual)
        )
    rms_nominal = _rms(lengths)
    if calibrated is not None:
        nominal_points, nominal_predicted = measured_and_predicted(
            nominal, data, options.registration
        )
        rms_nominal = _rms(np.linalg.norm(nominal_points - nominal_predicted, axis=1))
    bound, basis = residual_bound(lengths, options.noise_m)
    return DataMarks(
        points,
        predicted,
        predicted + magnification * residuals,
        residual_classes(lengths, bound),
        bound,
        basis,
        magnification,
        max_residual,
        rms_nominal,
        _rms(lengths) if calibrated is not None else None,
        options.pose_row,
    )
