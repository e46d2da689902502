"""Joint values of a :class:`~modcal_pin.robot.model.KinematicModel`'s chain joints: their shape
checked, and held against the URDF limits (rad, or m for prismatic joints)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidValueError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

LIMIT_TOLERANCE_RAD = (
    0.02  # a reading this far past a joint limit is a sensor's or a file's mistake
)
LIMIT_TOLERANCE_M = 0.002


class JointLimits:
    """The joint-value checks of :class:`~modcal_pin.robot.model.KinematicModel` (a base class:
    it reads the model's chain joints and its Pinocchio model)."""

    _model: pin.Model
    joints: tuple[str, ...]
    joint_kinds: tuple[str, ...]
    joint_ids: tuple[int, ...]

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper joint-value limits (rad or m); continuous joints get [-pi, pi]."""
        lo, hi = np.empty(self.n_joints), np.empty(self.n_joints)
        for k, (j, kind) in enumerate(zip(self.joint_ids, self.joint_kinds)):
            if kind == "continuous":
                lo[k], hi[k] = -np.pi, np.pi
            else:
                iq = self._model.joints[j].idx_q
                lo[k], hi[k] = (
                    self._model.lowerPositionLimit[iq],
                    self._model.upperPositionLimit[iq],
                )
        return lo, hi

    def check_limits(
        self,
        values: ArrayLike,
        tolerance_rad: float = LIMIT_TOLERANCE_RAD,
        tolerance_m: float = LIMIT_TOLERANCE_M,
    ) -> list[str]:
        """Joint readings (N, n_joints) against the URDF limits: a reading beyond a limit by more
        than the tolerance (rad, or m for prismatic joints) is an :class:`InvalidValueError` naming
        the row (0-based) and joint; readings past it by less are returned as warnings."""
        values = self.check_values(values)
        lo, hi = self.joint_limits()
        excesses, tolerances = (
            self.limit_excess(values),
            self.limit_tolerances(tolerance_rad, tolerance_m),
        )
        warnings = []
        for k, kind in enumerate(self.joint_kinds):
            excess, tolerance = excesses[:, k], tolerances[k]
            unit = "m" if kind == "prismatic" else "rad"
            bad = np.flatnonzero(excess > tolerance)
            if bad.size:
                row = int(bad[0])
                more = f" (and {bad.size - 1} more rows)" if bad.size > 1 else ""
                raise InvalidValueError(
                    f"data row {row} (0-based): joint {self.joints[k]!r} reads "
                    f"{values[row, k]:.6g} {unit}, beyond its limits [{lo[k]:.6g}, {hi[k]:.6g}] "
                    f"by more than {tolerance:g} {unit}{more}; fix or drop the row"
                )
            grazing = np.flatnonzero(excess > 0)
            if grazing.size:
                warnings.append(
                    f"joint {self.joints[k]!r} is past its limits [{lo[k]:.6g}, {hi[k]:.6g}] by "
                    "at most "
                    f"{excess.max():.3g} {unit} in {grazing.size} row(s) "
                    f"(first: data row {int(grazing[0])})"
                )
        return warnings

    def limit_excess(self, values: ArrayLike) -> np.ndarray:
        """How far each reading (N, n_joints) lies past its joint's URDF limits (rad, or m for
        prismatic joints): 0 within them, and for continuous joints or joints without finite limits.
        """
        values = self.check_values(values)
        lo, hi = self.joint_limits()
        bounded = np.isfinite(lo) & np.isfinite(hi) & (np.array(self.joint_kinds) != "continuous")
        lo, hi = np.where(bounded, lo, -np.inf), np.where(bounded, hi, np.inf)
        return np.maximum(np.maximum(lo - values, values - hi), 0.0)

    def limit_tolerances(
        self, tolerance_rad: float = LIMIT_TOLERANCE_RAD, tolerance_m: float = LIMIT_TOLERANCE_M
    ) -> np.ndarray:
        """Per chain joint, how far past a limit a reading may lie before it is an error
        (rad or m)."""
        return np.array(
            [tolerance_m if kind == "prismatic" else tolerance_rad for kind in self.joint_kinds]
        )

    def check_values(self, values: ArrayLike) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        if values.ndim == 1:
            values = values[None, :]
        if values.ndim != 2 or values.shape[1] != self.n_joints:
            raise InvalidValueError(
                f"joint values have shape {values.shape}; expected (N, {self.n_joints}) "
                f"for the chain joints {list(self.joints)}"
            )
        if not np.all(np.isfinite(values)):
            raise InvalidValueError("joint values contain NaN or infinity")
        return values
