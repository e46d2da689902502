"""The calibration experiment before anything is measured: what each configuration would tell.

An :class:`ExperimentDesign` linearises the measurement model at the nominal robot (with typical
manufacturing errors, see ``typical_error``), with the registration (device frame, markers)
unknown as in :func:`~modcal_pin.engine.identify.identify` unless said known (an
:class:`Experiment` says what is measured, with which noise). A configuration's rows of the
noise-weighted regressor are expressed in the identifiable subspace of a pool of configurations
(registration coordinates first; :mod:`modcal_pin.engine.subspace`), so that information matrices
of any subsets of the pool add up and compare. Parameters are in m and rad; regressor rows are in
units of the measurement noise.

From the information ``M`` of a set, the parameter covariance after calibration is ``M^-1`` (the
weighted least-squares fit with weights equal to the true noise), and the predicted error of the
calibrated prediction of the measured point at a configuration ``q`` is ``J_q dx``: its mean square
over configurations is ``trace(W M^-1)`` with ``W`` the mean of ``J_q^T J_q`` (the model error,
without measurement noise). A held-out measurement adds its own noise: ``3 noise^2`` per row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.error_model import ErrorGeometry, ErrorLayout, apply_errors, registration_blocks
from ..engine.objective import residual_weights
from ..engine.observability import Observability, indices, schur_complement, schur_eigenvalues
from ..engine.registration import Registration
from ..engine.residuals import Linearizer
from ..engine.subspace import registration_first
from ..exceptions import InvalidValueError
from ..measurements.measurement_set import MEASURES
from ..measurements.probe import probe_set
from ..robot.model import KinematicModel
from .simulate import random_errors


@dataclass(frozen=True)
class PredictedAccuracy:
    """Predicted RMS errors after calibration [m, rad]: ``model_*`` of the calibrated prediction of
    the measured point against the truth (no measurement noise), ``heldout_*`` of held-out
    measurements (with their noise). Orientation figures are None for position data; all are None
    when the set leaves a direction unidentified (``unidentified`` counts them)."""

    model_rms_position_m: float | None
    heldout_rms_position_m: float | None
    model_rms_orientation_rad: float | None
    heldout_rms_orientation_rad: float | None
    unidentified: int

    def as_dict(self) -> dict:
        out = {
            "model_rms_position_m": self.model_rms_position_m,
            "heldout_rms_position_m": self.heldout_rms_position_m,
        }
        if (
            self.model_rms_orientation_rad is not None
            or self.heldout_rms_orientation_rad is not None
        ):
            out.update(
                model_rms_orientation_rad=self.model_rms_orientation_rad,
                heldout_rms_orientation_rad=self.heldout_rms_orientation_rad,
            )
        if self.unidentified:
            out["unidentified_directions"] = self.unidentified
        return out


@dataclass(frozen=True)
class Experiment:
    """What a calibration will measure and assume: ``measure`` "pose" or "position", the
    measurement noise per axis ``noise_m`` [m] and ``noise_rad`` [rad] (which also weights the
    calibration's residuals), and ``known_base``/``known_marker`` as for
    :func:`~modcal_pin.engine.identify.identify`."""

    measure: str = "pose"
    noise_m: float = 5e-5
    noise_rad: float = 1e-4
    known_base: bool = False
    known_marker: bool = False

    def __post_init__(self) -> None:
        if self.measure not in MEASURES:
            raise InvalidValueError(f"measure {self.measure!r}; allowed: {MEASURES}")
        for name in ("noise_m", "noise_rad"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise InvalidValueError(f"{name} = {value!r}; it must be a positive number")


class ExperimentDesign:
    """The linearised experiment of ``model`` with the robot's error ``layout`` and the
    registration.

    ``pool`` (N, J): chain-joint values whose identifiable subspace the design works in (the
    candidates of a pose selection, or many random configurations); ``experiment``: what is
    measured, its noise and the registration (:class:`Experiment`; default: poses).
    ``typical_error`` [m, rad]: the design is linearised at the nominal robot with errors of this
    standard deviation (a fixed draw), as a real robot has them: a direction that only the ideal
    geometry hides (exactly parallel axes) is then weakly identifiable, as it will be in the data.
    """

    def __init__(
        self,
        model: KinematicModel,
        layout: ErrorLayout,
        pool: np.ndarray,
        experiment: Experiment | None = None,
        *,
        rank_rtol: float = 1e-9,
        typical_error: float = 1e-3,
    ) -> None:
        experiment = Experiment() if experiment is None else experiment
        if not isinstance(experiment, Experiment):
            raise InvalidValueError(
                f"experiment must be an Experiment; got a {type(experiment).__name__}"
            )
        if any(b.is_registration for b in layout.blocks):
            raise InvalidValueError(
                "give the robot's layout; the registration is set by known_base and known_marker"
            )
        measure, known_base, known_marker = (
            experiment.measure,
            experiment.known_base,
            experiment.known_marker,
        )
        self.experiment = experiment
        self.model, self.measure = model, measure
        self.noise_m, self.noise_rad = float(experiment.noise_m), float(experiment.noise_rad)
        self.k = 6 if measure == "pose" else 3
        self.n_frames = len(model.frames)
        keys = tuple(model.frames)
        self.layout = registration_blocks(
            layout,
            () if known_marker else keys,
            base=not known_base,
            translation_only=measure == "position",
        )
        self.geometry = ErrorGeometry(model, self.layout)
        drawn = random_errors(
            layout, np.random.default_rng(0), typical_error, typical_error, typical_error
        )
        self.typical_robot = apply_errors(model, drawn)
        self._registration = Registration.identity(keys)
        A = self._weighted(self._jacobian(model.check_values(pool)))
        sub = registration_first(
            A.reshape(-1, A.shape[-1]),
            self.layout.is_registration,
            np.ones(self.layout.size, bool),
            rank_rtol,
        )
        self.basis = sub.basis
        self.n_registration = sub.rank - len(sub.robot_singular_values)
        self.rank_rtol = rank_rtol

    @property
    def dimension(self) -> int:
        """Identifiable directions of the pool: registration and robot."""
        return self.basis.shape[1]

    @property
    def robot_dimension(self) -> int:
        return self.dimension - self.n_registration

    def _jacobian(self, values: np.ndarray) -> np.ndarray:
        """Jacobian (N * frames, k, n) of the predicted measurements at ``values``, rows per
        configuration then per measured frame; parameters in m and rad."""
        model, n = self.model, len(values)
        rows = np.repeat(values, self.n_frames, axis=0)
        frames = tuple(model.frames) * n if self.n_frames > 1 else ()
        probe = probe_set(model, rows, self.measure, frames)
        linearizer = Linearizer(self.geometry, probe, self.measure, jacobian="adjoint")
        offsets = np.zeros(len(self.layout.blocks))
        jacobian = linearizer.evaluate(self.typical_robot, offsets, self._registration).jacobian
        if jacobian is None:
            raise InvalidValueError("internal: a linearisation without its Jacobian")
        return jacobian

    def _weighted(self, jacobian: np.ndarray) -> np.ndarray:
        w = residual_weights(None, jacobian.shape[0], self.k, self.noise_m, self.noise_rad)
        return jacobian * w[:, :, None]

    def rows(self, values: np.ndarray) -> np.ndarray:
        """Each configuration's noise-weighted regressor rows (N, frames * k, p) in the design's
        coordinates (registration first)."""
        values = self.model.check_values(values)
        weighted = self._weighted(self._jacobian(values)) @ self.basis
        return weighted.reshape(len(values), self.n_frames * self.k, self.dimension)

    def prediction_weights(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """``W`` (p, p) for positions and, for pose data, orientations: the mean over ``values`` and
        the measured frames of ``J^T J`` of the prediction's position (rotation) rows."""
        J = self._jacobian(self.model.check_values(values)) @ self.basis
        position = np.einsum("nki,nkj->ij", J[:, :3], J[:, :3]) / len(J)
        rotation = np.einsum("nki,nkj->ij", J[:, 3:], J[:, 3:]) / len(J) if self.k == 6 else None
        return position, rotation

    def observability(self, set_rows: np.ndarray) -> Observability:
        """O1-O5 and D of a set given by its rows ``set_rows`` (N, rows, p)."""
        M = information(set_rows)
        return indices(
            np.sqrt(schur_eigenvalues(M, self.n_registration)),
            len(set_rows),
            self.robot_dimension,
            self.rank_rtol,
        )

    def predicted_accuracy(
        self,
        set_rows: np.ndarray,
        weights: tuple[np.ndarray, np.ndarray | None],
        max_std: float = 0.05,
    ) -> PredictedAccuracy:
        """What calibrating on the set with rows ``set_rows`` (N, rows, p) should achieve, averaged as
        ``weights`` (:meth:`prediction_weights`) say. Like the calibration, robot directions whose
        standard deviation would exceed ``max_std`` (m or rad) are left out of the fit."""
        M = information(set_rows)
        s = np.linalg.eigvalsh(M)
        missing = int(np.sum(s <= self.rank_rtol * max(float(s[-1]), 1e-300)))
        if missing:
            return PredictedAccuracy(None, None, None, None, missing)
        covariance = self._covariance(M, max_std)
        W_pos, W_rot = weights
        model_pos = float(np.sqrt(max(np.trace(W_pos @ covariance), 0.0)))
        held_pos = float(np.sqrt(model_pos**2 + 3 * self.noise_m**2))
        model_rot = held_rot = None
        if W_rot is not None:
            model_rot = float(np.sqrt(max(np.trace(W_rot @ covariance), 0.0)))
            held_rot = float(np.sqrt(model_rot**2 + 3 * self.noise_rad**2))
        return PredictedAccuracy(model_pos, held_pos, model_rot, held_rot, 0)

    def _covariance(self, M: np.ndarray, max_std: float) -> np.ndarray:
        """The fit's covariance (p, p) from the information ``M``, in the robot directions it
        keeps."""
        a = self.n_registration
        if not max_std or a == M.shape[0]:
            return np.linalg.inv(M)
        lam, V = np.linalg.eigh(schur_complement(M, a))
        keep = V[:, np.sqrt(np.maximum(lam, 0.0)) >= 1.0 / max_std]
        T = np.zeros((M.shape[0], a + keep.shape[1]))
        T[:a, :a] = np.eye(a)
        T[a:, a:] = keep
        return T @ np.linalg.inv(T.T @ M @ T) @ T.T


def information(set_rows: np.ndarray) -> np.ndarray:
    """The information matrix (p, p) of a set of configurations' rows ``set_rows`` (N, rows, p)."""
    flat = set_rows.reshape(-1, set_rows.shape[-1])
    return flat.T @ flat
