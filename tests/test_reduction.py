"""The reduction of a least-squares problem by the normal equations against QR (reduction.py)."""

import numpy as np

from modcal_pin.engine.reduction import RotationRows, _by_normal_equations, _by_qr, reduce_blocks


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


def counting(blocks):
    """``blocks`` with the number of passes made over them (``.passes``)."""

    def passing():
        passing.passes += 1
        return blocks()

    passing.passes = 0
    return passing


def test_a_known_rank_spares_the_second_pass_and_gives_the_same_problem():
    rng = np.random.default_rng(5)
    A = rng.normal(0, 1, (9000, 12))
    A[:, 10] = A[:, 0] - 2 * A[:, 3]  # two directions no data can see: rank 10
    A[:, 11] = 0.5 * A[:, 7]
    y = A @ rng.normal(0, 1, 12) + rng.normal(0, 1e-3, 9000)
    checked, known = counting(blocks_of(A, y)), counting(blocks_of(A, y))
    reference = _by_normal_equations(checked, 12, 9000, 1e-9)
    bounded = _by_normal_equations(known, 12, 9000, 1e-9, most=10)
    assert (checked.passes, known.passes) == (2, 1)
    same_problem(bounded, reference, 0.0)
    same_problem(bounded, _by_qr(blocks_of(A, y), 12, 9000), 1e-12)


def test_a_bound_the_normal_equations_do_not_reach_still_checks_the_rest():
    """Rank 6 with one weak direction: the Gram matrix resolves 5, so a bound of 6 leaves the
    weak direction to the second pass, which hands the problem to QR."""
    rng = np.random.default_rng(6)
    A = rng.normal(0, 1, (9000, 6))
    A[:, 5] = A[:, 0] + 1e-8 * rng.normal(0, 1, 9000)
    y = rng.normal(0, 1, 9000)
    assert _by_normal_equations(blocks_of(A, y), 6, 9000, 1e-9, most=6) is None
    same_problem(
        reduce_blocks(blocks_of(A, y), 6, 9000, 1e-9, most=6), _by_qr(blocks_of(A, y), 6, 9000), 0.0
    )


def test_a_direction_the_normal_equations_cannot_resolve_goes_to_qr():
    rng = np.random.default_rng(6)
    A = rng.normal(0, 1, (9000, 6))
    A[:, 5] = A[:, 0] + 1e-8 * rng.normal(0, 1, 9000)  # weak, yet above a 1e-9 rank threshold
    y = rng.normal(0, 1, 9000)
    assert _by_normal_equations(blocks_of(A, y), 6, 9000, 1e-9) is None
    qr = _by_qr(blocks_of(A, y), 6, 9000)
    assert np.linalg.svd(qr.R, compute_uv=False)[-1] > 1e-9 * np.linalg.norm(A, 2)
    same_problem(reduce_blocks(blocks_of(A, y), 6, 9000, 1e-9), qr, 0.0)


def ad_form_equations(rng, poses: int, blocks: int):
    """Pose equations of Ad-form columns, ``[[R, hat(p) R], [0, R]]`` per block and pose, weighted
    1 (translations) and 3 (rotations): the translation rows, the full rows and ``psi``."""
    n = 6 * blocks
    top, bottom = np.zeros((poses, 3, n)), np.zeros((poses, 3, n))
    for b in range(blocks):
        R = np.linalg.qr(rng.normal(size=(poses, 3, 3)))[0]
        p = rng.normal(size=(poses, 3))
        hat = np.zeros((poses, 3, 3))
        hat[:, 0, 1], hat[:, 0, 2], hat[:, 1, 2] = -p[:, 2], p[:, 1], -p[:, 0]
        hat -= hat.transpose(0, 2, 1)
        top[:, :, 6 * b : 6 * b + 3], top[:, :, 6 * b + 3 : 6 * b + 6] = R, hat @ R
        bottom[:, :, 6 * b + 3 : 6 * b + 6] = R
    psi = np.zeros((n, n))
    for b in range(blocks):
        psi[6 * b + np.arange(3), 6 * b + 3 + np.arange(3)] = 1.0
    y = rng.normal(size=(poses, 6))
    A = np.concatenate([top, 3.0 * bottom], axis=1).reshape(-1, n)
    full = np.column_stack([A, (y * [1, 1, 1, 3, 3, 3]).reshape(-1)])
    translation = np.concatenate([top, y[:, :3, None], y[:, 3:, None]], axis=2)
    return translation.transpose(2, 1, 0), full, psi


def test_pose_equations_by_their_translation_rows_give_the_full_problem():
    rng = np.random.default_rng(8)
    translation, full, psi = ad_form_equations(rng, 900, 3)
    n, rotation = psi.shape[0], RotationRows(psi, 9.0)
    halves = lambda: (translation[:, :, s : s + 200].reshape(n + 2, -1) for s in range(0, 900, 200))  # noqa: E731
    reference = _by_qr(blocks_of(full[:, :n], full[:, n]), n, 5400)
    same_problem(_by_qr(halves, n, 5400, rotation), reference, 1e-12)
    normal = _by_normal_equations(halves, n, 5400, 1e-9, rotation)
    assert normal is not None
    same_problem(normal, reference, 1e-10)


def test_a_direction_only_the_rotation_rows_see_weakly_goes_to_qr():
    """A rotation column almost equal to another block's: the normal equations of the translation
    rows must still see that the rotation rows tell them apart, weakly, and hand over to QR."""
    rng = np.random.default_rng(9)
    translation, full, psi = ad_form_equations(rng, 900, 2)
    n = psi.shape[0]
    translation[9:12] = translation[3:6] + 1e-8 * rng.normal(size=(3, 3, 900))
    translation[6:9] = translation[0:3]  # block 1's translation rows: block 0's
    rotation = RotationRows(psi, 9.0)
    halves = lambda: (translation[:, :, s : s + 300].reshape(n + 2, -1) for s in range(0, 900, 300))  # noqa: E731
    assert _by_normal_equations(halves, n, 5400, 1e-9, rotation) is None
    by_qr = reduce_blocks(halves, n, 5400, 1e-9, rotation)
    assert np.linalg.svd(by_qr.R, compute_uv=False)[-1] > 0
