"""Rigid-body helpers on numpy arrays (vectorised over leading axes).

Conventions: homogeneous transforms are (..., 4, 4) arrays, ``T_a_b`` is frame b in frame a;
twists and errors are 6-vectors ordered linear first, ``(vx, vy, vz, wx, wy, wz)``, as in
Pinocchio's ``Motion`` and ``log6``. Units are metres and radians.

Pinocchio supplies the exponential and logarithm of single transforms (``pin.exp6``,
``pin.log6``); this module adds what Pinocchio does not vectorise: hats, adjoints, products
and the first-order (non-rigid) error form of the paper.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


def hat3(w: np.ndarray) -> np.ndarray:
    """Skew matrices (..., 3, 3) of vectors (..., 3): ``hat3(w) @ v == cross(w, v)``."""
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def hat6(xi: np.ndarray) -> np.ndarray:
    """se(3) matrices (..., 4, 4) of twists (..., 6) ordered (v, w)."""
    xi = np.asarray(xi, dtype=float)
    out = np.zeros(xi.shape[:-1] + (4, 4))
    out[..., :3, :3] = hat3(xi[..., 3:])
    out[..., :3, 3] = xi[..., :3]
    return out


def adjoint(T: np.ndarray) -> np.ndarray:
    """Adjoint matrices (..., 6, 6) ``[[R, hat(p) R], [0, R]]`` of transforms (..., 4, 4).

    ``adjoint(T) @ xi`` expresses in frame a a twist given in frame b, for ``T = T_a_b``.
    The formula is applied as written, so it also serves the paper's non-rigid matrices.
    """
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    out = np.zeros(T.shape[:-2] + (6, 6))
    out[..., :3, :3] = R
    out[..., 3:, 3:] = R
    out[..., :3, 3:] = hat3(T[..., :3, 3]) @ R
    return out


def is_rigid(T: np.ndarray, tolerance: float = 1e-12) -> bool:
    """Whether every transform (..., 4, 4) is rigid: an orthonormal rotation block (``R^T R = I``
    to ``tolerance``, entrywise) and the bottom row ``(0, 0, 0, 1)``."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    gram = np.swapaxes(R, -1, -2) @ R - np.eye(3)
    bottom = T[..., 3, :]
    return bool(
        np.all(np.abs(gram) <= tolerance)
        and np.all(bottom[..., :3] == 0.0)
        and np.all(bottom[..., 3] == 1.0)
    )


def relative(T_a: np.ndarray, T_b: np.ndarray) -> np.ndarray:
    """``T_a^-1 @ T_b`` (..., 4, 4): the rigid inverse (``R^T``) when every ``T_a`` is rigid, else a
    linear solve, exact for the paper's non-rigid (first-order) matrices too."""
    T_a = np.asarray(T_a, dtype=float)
    if is_rigid(T_a):
        return rigid_inverse(T_a) @ T_b
    return np.linalg.solve(T_a, T_b)


def rigid_inverse(T: np.ndarray) -> np.ndarray:
    """Inverses (..., 4, 4) of rigid transforms: ``[[R^T, -R^T p], [0, 1]]``."""
    T = np.asarray(T, dtype=float)
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def project_to_se3(T: np.ndarray) -> np.ndarray:
    """Nearest rigid transform: the rotation block replaced by its polar factor in SO(3)."""
    T = np.array(T, dtype=float)
    U, _, Vt = np.linalg.svd(T[..., :3, :3])
    D = np.ones(T.shape[:-2] + (3,))
    D[..., 2] = np.sign(np.linalg.det(U @ Vt))
    T[..., :3, :3] = (U * D[..., None, :]) @ Vt
    T[..., 3, :] = (0.0, 0.0, 0.0, 1.0)
    return T


def exp6(xi: np.ndarray) -> np.ndarray:
    """Rigid transform ``Exp(xi)`` (4, 4) of one twist (6,), by Pinocchio."""
    return pin.exp6(np.asarray(xi, dtype=float)).homogeneous


def log6(T: np.ndarray) -> np.ndarray:
    """Twist (6,) with ``Exp(log6(T)) == T`` of one transform (non-rigid input projected first)."""
    T = project_to_se3(T)
    return np.array(pin.log6(T).vector)


FEW = 16  # up to this many transforms, log6_many calls Pinocchio per row


def log6_many(T: np.ndarray) -> np.ndarray:
    """Twists (N, 6) of rigid transforms (N, 4, 4), vectorised; equal to Pinocchio's ``log6`` row by
    row (:func:`log6_components`)."""
    T = np.asarray(T, dtype=float)
    if len(T) <= FEW:  # Pinocchio's own, row by row: faster than the array expressions below
        return np.array([pin.log6(pin.SE3(M)).vector for M in T]).reshape(len(T), 6)
    return log6_components(T[:, :3, :3].transpose(1, 2, 0), T[:, :3, 3].T)


def log6_components(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Twists (N, 6) of rigid transforms given as rotation components ``R`` (3, 3, N) and
    translations ``p`` (3, N), equal to Pinocchio's ``log6`` row by row; rotations within 1e-3 rad
    of a half turn, where the closed form loses digits, are left to Pinocchio."""
    skew = np.stack([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # (3, N)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    theta = np.arctan2(0.5 * np.sqrt(np.sum(skew * skew, axis=0)), 0.5 * (trace - 1.0))
    small = theta < 1e-4
    safe = np.where(small, 1.0, theta)
    w = 0.5 * skew * np.where(small, 1.0 + theta**2 / 6.0, safe / np.sin(safe))
    theta2 = theta * theta
    coefficient = 1.0 / 12.0 + theta2 / 720.0 + theta2 * theta2 / 30240.0
    wide = np.flatnonzero(theta >= 2e-2)  # below, the closed form cancels digits: the series
    if wide.size:
        a = theta[wide]
        coefficient[wide] = 1.0 / a**2 - (1.0 + np.cos(a)) / (2.0 * a * np.sin(a))
    w_p = _cross(w, p)  # hat(w) p
    out = np.empty((p.shape[1], 6))
    out[:, :3] = (p - 0.5 * w_p + coefficient * _cross(w, w_p)).T
    out[:, 3:] = w.T
    for n in np.flatnonzero(theta > np.pi - 1e-3):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R[:, :, n], p[:, n]
        out[n] = pin.log6(pin.SE3(T)).vector
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (3, N) component arrays."""
    return np.stack(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def first_order(xi: np.ndarray) -> np.ndarray:
    """The paper's differential error transform ``I + hat(xi)`` (eq. 9): Trans(d) Rot(delta), not
    rigid."""
    return np.eye(4) + hat6(xi)


def error_transform(xi: np.ndarray, first_order_mode: bool) -> np.ndarray:
    """``Exp(xi)`` (rigid) or ``I + hat(xi)`` (the paper's first-order form)."""
    return first_order(xi) if first_order_mode else exp6(xi)


def joint_motion(twist: np.ndarray, amount: np.ndarray) -> np.ndarray:
    """``Exp(twist * amount)`` (N, 4, 4) for a pure rotation ``(0, w)`` or a pure translation
    ``(v, 0)`` twist."""
    amount = np.asarray(amount, dtype=float)
    v, w = twist[:3], twist[3:]
    T = np.tile(np.eye(4), amount.shape + (1, 1))
    if np.any(w):
        K = hat3(w)
        s, c = np.sin(amount)[..., None, None], np.cos(amount)[..., None, None]
        T[..., :3, :3] = np.eye(3) + s * K + (1 - c) * (K @ K)
    else:
        T[..., :3, 3] = amount[..., None] * v
    return T


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Rotation angles (...,) in [0, pi] of rotation matrices (..., 3, 3), robust near 0 and pi."""
    R = np.asarray(R, dtype=float)
    skew = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    trace = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=-1), 0.5 * (trace - 1.0))


def quaternion_to_matrix(quat_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) ordered (x, y, z, w)."""
    q = np.asarray(quat_xyzw, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) ordered (x, y, z, w), with w >= 0, of rotation matrices
    (..., 3, 3)."""
    R = np.asarray(R, dtype=float)
    out = np.array([pin.Quaternion(r).coeffs() for r in R.reshape(-1, 3, 3)]).reshape(-1, 4)
    out[out[:, 3] < 0] *= -1.0
    return out.reshape(R.shape[:-2] + (4,))


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of roll, pitch, yaw angles (..., 3) [rad].

    URDF convention (fixed axes X, then Y, then Z): ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``,
    as ``pinocchio.rpy.rpyToMatrix``.
    """
    rpy = np.asarray(rpy, dtype=float)
    cr, cp, cy = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sr, sp, sy = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    out = np.empty(rpy.shape[:-1] + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = (
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
    )
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = (
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
    )
    out[..., 2, 0], out[..., 2, 1], out[..., 2, 2] = -sp, cp * sr, cp * cr
    return out


def _wrap_near(angles: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``angles`` shifted by whole turns to lie within pi of ``reference`` (elementwise)."""
    return angles + 2.0 * np.pi * np.round((reference - angles) / (2.0 * np.pi))


def rpy_near(R: np.ndarray, reference: ArrayLike, tolerance: float = 1e-12) -> np.ndarray:
    """Roll, pitch, yaw (3,) [rad] of one rotation matrix (3, 3): of the triples with
    ``rpy_to_matrix(rpy) == R`` (to ``tolerance``, max entry), the one nearest ``reference``.

    Every triple of R is ``(r, p, y)`` or ``(r + pi, pi - p, y + pi)``, each angle up to whole
    turns; at gimbal lock (cos p = 0) only ``y - r`` (p = pi/2) or ``y + r`` (p = -pi/2) is fixed
    and the split nearest the reference is taken. Near (not at) gimbal lock a rotation off the
    two remaining directions has no triple near the reference: the nearest exact one is returned.
    """
    R = np.asarray(R, dtype=float)
    reference = np.asarray(reference, dtype=float).reshape(3)
    r, p, y = (float(v) for v in pin.rpy.matrixToRpy(R))
    bases = [np.array([r, p, y]), np.array([r + np.pi, np.pi - p, y + np.pi])]
    candidates = []
    for base in bases:
        candidates.append(base)
        if np.sin(base[1]) > 0:  # pitch near +pi/2: R depends on yaw - roll
            delta = float(
                _wrap_near(
                    np.array([(base[2] - base[0]) - (reference[2] - reference[0])]), np.zeros(1)
                )[0]
            )
            candidates.append(
                np.array([reference[0] - delta / 2, base[1], reference[2] + delta / 2])
            )
        else:  # pitch near -pi/2: R depends on yaw + roll
            delta = float(
                _wrap_near(
                    np.array([(base[2] + base[0]) - (reference[2] + reference[0])]), np.zeros(1)
                )[0]
            )
            candidates.append(
                np.array([reference[0] + delta / 2, base[1], reference[2] + delta / 2])
            )
    candidates = [_wrap_near(c, reference) for c in candidates]
    errors = [float(np.max(np.abs(rpy_to_matrix(c) - R))) for c in candidates]
    exact = [k for k, e in enumerate(errors) if e <= tolerance]
    if not exact:  # not a rotation to this precision: the best reproduction
        return candidates[int(np.argmin(errors))]
    return candidates[min(exact, key=lambda k: float(np.linalg.norm(candidates[k] - reference)))]
