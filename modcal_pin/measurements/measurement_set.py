"""Measured poses or points and the joint values they were taken at (the file formats:
:mod:`modcal_pin.measurements.measurement_files`).

Positions and orientations are of the measured point or marker in the measurement-device frame.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import InvalidValueError, UnknownNameError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

MEASURES = ("pose", "position")
FRAME_COLUMN = "frame"


@dataclass(frozen=True, eq=False)
class MeasurementSet:
    """N measurements, read-only, SI units.

    ``joint_names`` / ``joint_values`` (N, J): the joint readings of each row; ``positions`` (N, 3)
    [m] and, for poses, ``rotations`` (N, 3, 3): the measured point in the measurement-device frame;
    ``frames``: the measured frame of each row (empty when the file has no ``frame`` column);
    ``markers``: the marker label of each row when several markers on one body are measured (else
    empty); ``position_sigma`` (N, 3) [m]: per-row, per-axis standard deviation of the measured
    position in the device frame, or None; ``payload_kg`` (N,) [kg]: the payload each row was
    measured with (joint compliance, :mod:`modcal_pin.engine.compliance`), or None.
    """

    joint_names: tuple[str, ...]
    joint_values: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray | None = None
    frames: tuple[str, ...] = ()
    markers: tuple[str, ...] = ()
    position_sigma: np.ndarray | None = None
    payload_kg: np.ndarray | None = None

    def __post_init__(self) -> None:
        values = np.array(self.joint_values, dtype=float)
        positions = np.array(self.positions, dtype=float)
        n = positions.shape[0] if positions.ndim == 2 else -1
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise InvalidValueError(f"positions have shape {positions.shape}; expected (N, 3)")
        if values.shape != (n, len(self.joint_names)):
            raise InvalidValueError(
                f"joint values have shape {values.shape}; expected ({n}, {len(self.joint_names)})"
            )
        if len(set(self.joint_names)) != len(self.joint_names):
            raise InvalidValueError(f"joint names repeat: {list(self.joint_names)}")
        for name, array in (("joint values", values), ("positions", positions)):
            if not np.all(np.isfinite(array)):
                raise InvalidValueError(f"{name} contain NaN or infinity")
        arrays = {"joint_values": values, "positions": positions}
        if self.rotations is not None:
            rotations = np.array(self.rotations, dtype=float)
            if rotations.shape != (n, 3, 3) or not np.all(np.isfinite(rotations)):
                raise InvalidValueError(
                    f"rotations have shape {rotations.shape}; expected ({n}, 3, 3), finite"
                )
            arrays["rotations"] = rotations
        if self.position_sigma is not None:
            sigma = np.array(self.position_sigma, dtype=float)
            if sigma.shape != (n, 3):
                raise InvalidValueError(
                    f"position sigma has shape {sigma.shape}; expected ({n}, 3)"
                )
            if not np.all(np.isfinite(sigma) & (sigma > 0)):
                bad = np.argwhere(~(np.isfinite(sigma) & (sigma > 0)))[0]
                raise InvalidValueError(
                    f"position sigma of row {bad[0] + 1} is {sigma[bad[0]].tolist()} m; every "
                    "standard deviation must be finite and > 0"
                )
            arrays["position_sigma"] = sigma
        if self.payload_kg is not None:
            arrays["payload_kg"] = _payload_masses(self.payload_kg, n)
        if self.frames and len(self.frames) != n:
            raise InvalidValueError(f"{len(self.frames)} frame names for {n} measurements")
        if self.markers and len(self.markers) != n:
            raise InvalidValueError(f"{len(self.markers)} marker labels for {n} measurements")
        bad_labels = [m for m in self.markers if not isinstance(m, str) or not m]
        if bad_labels:
            raise InvalidValueError(
                f"marker label {bad_labels[0]!r}; marker labels must be non-empty strings"
            )
        for key, array in arrays.items():
            array.setflags(write=False)
            object.__setattr__(self, key, array)
        object.__setattr__(self, "frames", tuple(self.frames))
        object.__setattr__(self, "markers", tuple(self.markers))

    def __len__(self) -> int:
        return self.positions.shape[0]

    @property
    def measure(self) -> str:
        return "position" if self.rotations is None else "pose"

    @property
    def transforms(self) -> np.ndarray:
        """Measured transforms (N, 4, 4); poses only."""
        if self.rotations is None:
            raise InvalidValueError("these measurements are positions only; no orientations")
        T = np.tile(np.eye(4), (len(self), 1, 1))
        T[:, :3, :3], T[:, :3, 3] = self.rotations, self.positions
        return T

    def _with(self, positions, rotations, position_sigma, rows=slice(None)) -> MeasurementSet:
        def pick(labels):
            return tuple(np.asarray(labels, dtype=object)[rows]) if labels else ()

        return MeasurementSet(
            self.joint_names,
            self.joint_values[rows],
            positions,
            rotations,
            pick(self.frames),
            pick(self.markers),
            position_sigma,
            None if self.payload_kg is None else self.payload_kg[rows],
        )

    def with_joint_values(self, joints: Sequence[str], values: ArrayLike) -> MeasurementSet:
        """These measurements with the columns of ``joints`` (names of this set's joints) set to
        ``values`` (N, len(joints)) [rad or m]."""
        unknown = [j for j in joints if j not in self.joint_names]
        if unknown:
            raise UnknownNameError(f"joint(s) {unknown} are not columns of the data")
        out = np.array(self.joint_values, dtype=float)
        out[:, [self.joint_names.index(j) for j in joints]] = values
        return replace(self, joint_values=out)

    def as_measure(self, measure: str) -> MeasurementSet:
        """These measurements as full poses or positions only (dropping orientations)."""
        if measure not in MEASURES:
            raise InvalidValueError(f"measure {measure!r}; allowed: {MEASURES}")
        if measure == self.measure:
            return self
        if measure == "pose":
            raise InvalidValueError(
                "full poses were asked for, but the data hold positions only (no "
                'qx, qy, qz, qw or roll, pitch, yaw columns); use measure="position"'
            )
        return self._with(self.positions, None, self.position_sigma)

    def subset(self, rows: ArrayLike) -> MeasurementSet:
        rows = np.asarray(rows)
        rotations = None if self.rotations is None else self.rotations[rows]
        sigma = None if self.position_sigma is None else self.position_sigma[rows]
        return self._with(self.positions[rows], rotations, sigma, rows)

    def transformed(self, T: ArrayLike) -> MeasurementSet:
        """These measurements expressed in another frame; ``T`` (4, 4) rigid: the current frame in
        the new one.

        Positions become ``R p + t``, rotations ``R R_m``. Per-axis sigmas become the standard
        deviations along the new axes (exact for isotropic rows; correlations between axes are
        dropped).
        """
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidValueError(
                f"transform has shape {T.shape}; expected a finite (4, 4) rigid transform"
            )
        R, t = T[:3, :3], T[:3, 3]
        if (
            not np.allclose(R @ R.T, np.eye(3), atol=1e-9)
            or np.linalg.det(R) < 0
            or not np.array_equal(T[3], [0.0, 0.0, 0.0, 1.0])
        ):
            raise InvalidValueError(
                "transform is not rigid: its rotation block must be orthonormal with "
                "determinant +1 and its last row (0, 0, 0, 1)"
            )
        rotations = None if self.rotations is None else R @ self.rotations
        sigma = self.position_sigma
        if sigma is not None:
            isotropic = np.all(sigma == sigma[:, :1], axis=1, keepdims=True)
            sigma = np.where(isotropic, sigma, np.sqrt(sigma**2 @ (R**2).T))
        return self._with(self.positions @ R.T + t, rotations, sigma)

    def values_for(self, joints: Sequence[str], kinds: Sequence[str] | None = None) -> np.ndarray:
        """Joint values (N, len(joints)) in the order of ``joints``; every joint must be present.

        With ``kinds`` (revolute/continuous/prismatic per joint) the values are checked for
        plausible units.
        """
        missing = [j for j in joints if j not in self.joint_names]
        if missing:
            raise UnknownNameError(
                f"measurements lack the joint column(s) {missing}; the robot's chain needs "
                f"{list(joints)}; the data have {list(self.joint_names)}"
            )
        values = self.joint_values[:, [self.joint_names.index(j) for j in joints]]
        for k, kind in enumerate(kinds or ()):
            worst = float(np.max(np.abs(values[:, k]))) if len(values) else 0.0
            if kind in ("revolute", "continuous") and worst > 4 * math.pi:
                raise InvalidValueError(
                    f"joint {joints[k]!r} reaches {worst:g} rad; values look like degrees "
                    '(joint columns are radians; read them with revolute_unit="deg")'
                )
            if kind == "prismatic" and worst > 50.0:
                raise InvalidValueError(
                    f"prismatic joint {joints[k]!r} reaches {worst:g} m; values look like "
                    'millimetres (read them with prismatic_unit="mm")'
                )
        return values

    def frame_index_for(self, measured_frames: Iterable[str]) -> np.ndarray:
        """Row -> index into ``measured_frames``; rows without a frame column use the only frame."""
        measured_frames = list(measured_frames)
        if not self.frames:
            if len(measured_frames) != 1:
                raise InvalidValueError(
                    f"several frames are measured ({measured_frames}) but the data have no "
                    f"'{FRAME_COLUMN}' column saying which row is which"
                )
            return np.zeros(len(self), dtype=int)
        unknown = sorted(set(self.frames) - set(measured_frames))
        if unknown:
            raise UnknownNameError(
                f"data rows name frame(s) {unknown} that are not measured; measured "
                f"frames: {measured_frames}"
            )
        lookup = {name: k for k, name in enumerate(measured_frames)}
        return np.array([lookup[f] for f in self.frames], dtype=int)

    def point_keys(self, measured_frames: Iterable[str]) -> tuple[tuple[str, ...], np.ndarray]:
        """The distinct measured points in first-appearance order, and each row's index into them.

        A point's key is its frame name, or ``"frame:marker"`` when the rows carry marker labels.
        """
        names = list(measured_frames)
        index = self.frame_index_for(names)
        if not self.markers and not self.frames and len(self):  # one frame, one point
            return (names[0],), index
        frames = [names[k] for k in index]
        keys = [f"{f}:{m}" for f, m in zip(frames, self.markers)] if self.markers else frames
        order = {key: k for k, key in enumerate(dict.fromkeys(keys))}
        return tuple(order), np.array([order[key] for key in keys], dtype=int)


def _payload_masses(masses: ArrayLike, n: int) -> np.ndarray:
    """Per-row payload masses (n,) [kg], checked: finite and >= 0."""
    mass = np.array(masses, dtype=float)
    if mass.shape != (n,):
        raise InvalidValueError(f"payload masses have shape {mass.shape}; expected ({n},)")
    bad = np.flatnonzero(~(np.isfinite(mass) & (mass >= 0)))
    if bad.size:
        raise InvalidValueError(
            f"payload mass of row {bad[0] + 1} is {mass[bad[0]]} kg; it must be finite and >= 0"
        )
    return mass
