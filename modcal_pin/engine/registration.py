"""Registration: where the measurement device sees the robot, and where each marker sits.

A tracker or mocap system measures a marker (a point, or a rigid body for full poses) in its own
frame. What it records is

    T_device_marker = T_device_base  T_base_frame(q)  T_frame_marker

with ``T_base_frame(q)`` the robot's forward kinematics of the measured frame. The device frame
``T_device_base`` and the marker offsets ``T_frame_marker`` (one per measured point) are the
registration: estimated with the robot, never written into it. Position data see only the marker's
translation; its rotation stays the identity.

:func:`initial_registration` gives the closed-form start that lets any device frame converge: a
point-set (Kabsch) fit of the measured positions to the nominal ones, alternated with linear
least squares for the marker offsets.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidValueError, UnknownNameError

_ALTERNATIONS = 20


@dataclass(frozen=True, eq=False)
class Registration:
    """``base``: T_device_base (4, 4); ``keys``: measured-point keys (a frame name, or
    ``frame:marker`` when several markers sit on one frame); ``markers``: T_frame_marker (K, 4, 4)
    per key. Metres; read-only."""

    base: np.ndarray
    keys: tuple[str, ...]
    markers: np.ndarray

    def __post_init__(self) -> None:
        base = np.array(self.base, dtype=float)
        markers = np.array(self.markers, dtype=float).reshape(-1, 4, 4)
        if base.shape != (4, 4) or markers.shape[0] != len(self.keys):
            raise InvalidValueError(
                f"registration needs a (4, 4) base and one (4, 4) marker per key; got "
                f"{base.shape} and {markers.shape[0]} markers for {len(self.keys)} keys"
            )
        for array in (base, markers):
            array.setflags(write=False)
        object.__setattr__(self, "base", base)
        object.__setattr__(self, "markers", markers)
        object.__setattr__(self, "keys", tuple(self.keys))

    @classmethod
    def identity(cls, keys: Sequence[str]) -> Registration:
        keys = tuple(keys)
        return cls(np.eye(4), keys, np.tile(np.eye(4), (len(keys), 1, 1)))

    def marker(self, key: str) -> np.ndarray:
        """T_frame_marker (4, 4) of a measured point."""
        if key not in self.keys:
            raise UnknownNameError(
                f"no marker {key!r} in the registration; markers: {list(self.keys)}"
            )
        return self.markers[self.keys.index(key)]

    def index_of(self, keys: Sequence[str]) -> np.ndarray:
        """Indices into ``keys`` of this registration for other measured-point keys (e.g. held-out
        data)."""
        missing = [k for k in keys if k not in self.keys]
        if missing:
            raise UnknownNameError(
                f"measured point(s) {missing} were not in the calibration data; the "
                f"registration knows {list(self.keys)}"
            )
        return np.array([self.keys.index(k) for k in keys], dtype=int)

    def predict(self, frame_poses: np.ndarray, point_index: np.ndarray) -> np.ndarray:
        """What the device measures, T_device_marker (N, 4, 4), from T_base_frame (N, 4, 4) and each
        row's index into ``keys``."""
        return self.base @ frame_poses @ self.markers[np.asarray(point_index, dtype=int)]

    def as_dict(self) -> dict:
        """JSON-ready: ``base.matrix`` (T_device_base as nested lists) and ``markers.<key>.xyz`` [m]
        with ``markers.<key>.matrix``."""
        return {
            "base": {"matrix": self.base.tolist()},
            "markers": {
                k: {"xyz": M[:3, 3].tolist(), "matrix": M.tolist()}
                for k, M in zip(self.keys, self.markers)
            },
        }


def kabsch(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rigid transform T (4, 4) minimising ``sum |T source_i - target_i|^2`` over points (N,
    3)."""
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    H = (source - mu_s).T @ (target - mu_t)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    T = np.eye(4)
    T[:3, :3] = Vt.T @ D @ U.T
    T[:3, 3] = mu_t - T[:3, :3] @ mu_s
    return T


def _nearest_rotation(M: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    return U @ D @ Vt


@dataclass(frozen=True, eq=False, repr=False)
class Observed:
    """What the device measured of each row: ``positions`` (N, 3), ``rotations`` (N, 3, 3) or None,
    and which measured point each row is (``point_index`` into ``keys``)."""

    positions: np.ndarray
    rotations: np.ndarray | None
    keys: tuple[str, ...]
    point_index: np.ndarray


def initial_registration(
    frame_poses: np.ndarray, observed: Observed, *, base: bool, markers: bool
) -> Registration:
    """Closed-form registration of measurements against nominal forward kinematics.

    ``frame_poses`` (N, 4, 4): T_base_frame of each row's measured frame; ``observed``: what the
    device measured. ``base`` / ``markers`` say what is unknown (the rest stays the identity).
    Alternates a Kabsch fit of the device frame with linear least squares for the marker
    translations; with rotations, each marker's rotation is the mean relative rotation.
    """
    keys, positions, rotations = tuple(observed.keys), observed.positions, observed.rotations
    point_index = np.asarray(observed.point_index, dtype=int)
    device = np.eye(4)
    M = np.tile(np.eye(4), (len(keys), 1, 1))
    R_f, t_f = frame_poses[:, :3, :3], frame_poses[:, :3, 3]
    for _ in range(_ALTERNATIONS if markers else 1):
        if base:
            nominal = t_f + np.einsum("nij,nj->ni", R_f, M[point_index, :3, 3])
            device = kabsch(nominal, positions)
        if not markers:
            break
        for k in range(len(keys)):
            rows = point_index == k
            A = (device[:3, :3] @ R_f[rows]).reshape(-1, 3)
            b = (positions[rows] - t_f[rows] @ device[:3, :3].T - device[:3, 3]).reshape(-1)
            M[k, :3, 3] = np.linalg.lstsq(A, b, rcond=None)[0]
    if markers and rotations is not None:
        for k in range(len(keys)):
            rows = point_index == k
            relative = np.swapaxes(device[:3, :3] @ R_f[rows], 1, 2) @ rotations[rows]
            M[k, :3, :3] = _nearest_rotation(relative.sum(axis=0))
    return Registration(device, keys, M)
