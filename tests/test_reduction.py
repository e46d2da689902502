"""The reduction of a least-squares problem by the normal equations against QR (reduction.py)."""

import numpy as np

from modcal_pin.engine.reduction import _by_normal_equations, _by_qr, reduce_blocks


def blocks_of(A: np.ndarray, y: np.ndarray, size: int = 1000):
    """A pass over ``[A | y]^T`` in blocks of equations."""
    return lambda: (
        np.vstack([A[s : s + size].T, y[None, s : s + size]]) for s in range(0, len(y), size)
    )


def same_problem(a, b, tol):
    """The same least-squares problem: R^T R, R^T z and |y|^2 agree (R is unique up to row
    signs)."""
    scale = np.abs(a.R).max() ** 2
    assert np.max(np.abs(a.R.T @ a.R - b.R.T @ b.R)) <= tol * scale
    assert (
        np.max(np.abs(a.R.T @ a.z - b.R.T @ b.z))
        <= tol * scale * np.abs(a.z).max() / np.abs(a.R).max()
    )
    assert abs(a.residual_norm2 - b.residual_norm2) <= tol * a.residual_norm2
    assert a.m == b.m


def test_normal_equations_give_the_qr_problem_with_a_structural_null_space():
    rng = np.random.default_rng(5)
    A = rng.normal(0, 1, (9000, 12))
    A[:, 10] = A[:, 0] - 2 * A[:, 3]  # two directions no data can see
    A[:, 11] = 0.5 * A[:, 7]
    y = A @ rng.normal(0, 1, 12) + rng.normal(0, 1e-3, 9000)
    normal = _by_normal_equations(blocks_of(A, y), 12, 9000, 1e-9)
    assert normal is not None
    same_problem(normal, _by_qr(blocks_of(A, y), 12, 9000), 1e-12)


def test_a_direction_the_normal_equations_cannot_resolve_goes_to_qr():
    rng = np.random.default_rng(6)
    A = rng.normal(0, 1, (9000, 6))
    A[:, 5] = A[:, 0] + 1e-8 * rng.normal(0, 1, 9000)  # weak, yet above a 1e-9 rank threshold
    y = rng.normal(0, 1, 9000)
    assert _by_normal_equations(blocks_of(A, y), 6, 9000, 1e-9) is None
    qr = _by_qr(blocks_of(A, y), 6, 9000)
    assert np.linalg.svd(qr.R, compute_uv=False)[-1] > 1e-9 * np.linalg.norm(A, 2)
    same_problem(reduce_blocks(blocks_of(A, y), 6, 9000, 1e-9), qr, 0.0)
