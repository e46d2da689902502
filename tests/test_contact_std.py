"""The std a contact fit reports for its planes, points and tool point against the spread of the
same fit over noise draws (Monte Carlo): the same touches of a true UR10, each seed moving every
touch by its own noise (the joint step that moves its residual by a draw of the contact noise, to
first order), refitted. The spread is around the fit's own answer, not the truth: the targets
take what the robot's unseen errors near its base would explain (the registration-first gauge),
the same for every draw."""

from __future__ import annotations

import numpy as np
import pytest

from modcal_pin import error_layout, load_model
from modcal_pin.engine.contact_fit import (
    MOMENTS,
    ContactProblem,
    contact_residuals,
    identify_contacts,
    touch_residuals,
)
from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.measurements.contacts import ContactSet
from modcal_pin.planning.contact_campaign import Campaign, contact_campaign
from modcal_pin.planning.simulate import random_errors

NOISE_M, NOISE_RAD = 2e-5, 1e-4
MARKER = np.array([0.01, -0.01, 0.08])
FITS = 20
STEP = 1e-6  # rad: the central differences of the touch residuals in the joints


def _residuals(truth, values: np.ndarray, kind: str, targets: dict, names) -> np.ndarray:
    """Each touch's residual components (N, c) at ``values`` on the true targets: a flush
    touch's distance from its plane and its tool axis's two tilts across the normal (an
    orthonormal pair), a fixed point's offset (3)."""
    poses = truth.frame_placements(values)
    tip = np.einsum("nij,j->ni", poses[:, :3, :3], MARKER) + poses[:, :3, 3]
    out = []
    for i, name in enumerate(names):
        if kind == "point":
            out.append(tip[i] - targets["points"][name]["xyz"])
            continue
        n = np.array(targets["planes"][name]["normal"])
        e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        axis = -poses[i, :3, 2]  # the campaign's flush axis: -z
        offset = targets["planes"][name]["offset_m"]
        out.append([n @ tip[i] - offset, axis @ e1, axis @ np.cross(n, e1)])
    return np.array(out)


def _noisy_values(truth, contacts: ContactSet, kind: str, targets: dict, rng) -> np.ndarray:
    """The joint values at which each touch's residual is a draw of the contact noise (to first
    order: the least joint step along each touch's own Jacobian)."""
    values, names = np.array(contacts.joint_values), contacts.targets
    sigma = np.array([NOISE_M] * 3 if kind == "point" else [NOISE_M, NOISE_RAD, NOISE_RAD])
    J = np.zeros((len(values), len(sigma), values.shape[1]))
    for j in range(values.shape[1]):
        step = np.zeros(values.shape[1])
        step[j] = STEP
        plus = _residuals(truth, values + step, kind, targets, names)
        minus = _residuals(truth, values - step, kind, targets, names)
        J[:, :, j] = (plus - minus) / (2 * STEP)
    draws = rng.normal(0.0, sigma, (len(values), len(sigma)))
    return values + np.einsum("nij,nj->ni", np.linalg.pinv(J), draws)


def _fits(kind: str, targets: int, touches: int, seed: int) -> tuple[list, dict, ContactSet]:
    """``FITS`` fits of the same touches, each with its own noise; the true targets; the last
    fit's touches."""
    rng = np.random.default_rng(seed)
    model = load_model("ur10", ["tool0"])
    layout = error_layout(model)
    truth = apply_errors(model, random_errors(layout, rng, 1e-3, 1e-3, 0.0))
    exact, truths = contact_campaign(
        truth, Campaign(kind, targets, touches, 0.0, 0.0, tuple(MARKER)), rng
    )
    assert np.abs(_residuals(truth, exact.joint_values, kind, truths, exact.targets)).max() < 1e-8
    results = []
    for _ in range(FITS):
        values = _noisy_values(truth, exact, kind, truths, rng)
        touched = ContactSet(exact.joint_names, values, exact.kinds, exact.targets, exact.axes)
        results.append(identify_contacts(ContactProblem(model, touched, layout)))
    return results, truths, touched


def _ratios(found: np.ndarray, reported: np.ndarray) -> np.ndarray:
    """The empirical std over the fits (axis 0) over the RMS of the reported std."""
    return np.std(found, axis=0, ddof=1) / np.sqrt(np.mean(reported**2, axis=0))


def _assert_spread(ratios: np.ndarray) -> None:
    """Every ratio of empirical to reported std near one (20 fits: a sample std is good to about
    16 %), and their pooled variance closer."""
    assert 0.6 < ratios.min() and ratios.max() < 1.6, ratios
    assert 0.8 < np.sqrt(np.mean(ratios**2)) < 1.25, ratios


@pytest.fixture(scope="module")
def flush_fits():
    return _fits("flush", 2, 15, 11)


def test_plane_std_matches_the_spread_of_flush_fits(flush_fits):
    results, truths, _ = flush_fits
    for name in truths["planes"]:
        planes = [r.planes[name] for r in results]
        offsets = np.array([p["offset_m"] for p in planes])
        offset_std = np.array([p["std"]["offset_m"] for p in planes])
        normals = np.array([p["normal"] for p in planes])
        mean = normals.mean(axis=0) / np.linalg.norm(normals.mean(axis=0))
        turns = np.cross(mean, normals - mean)  # each normal's tilt from the mean [rad]
        axes = np.array(planes[0]["std"]["tilt_axes"])  # (2, 3), the principal tilt axes
        tilts = turns @ axes.T
        tilt_std = np.array([p["std"]["tilt_rad"] for p in planes])
        ratios = np.r_[_ratios(offsets, offset_std), _ratios(tilts, tilt_std)]
        _assert_spread(ratios)
        assert np.abs(axes @ mean).max() < 1e-3  # the tilt axes lie in the plane
        assert not any(p["identifiable"]["offset_m"] for p in planes)  # against the tool length
        assert all(all(p["identifiable"]["tilt_rad"]) for p in planes)


@pytest.fixture(scope="module")
def point_fits():
    return _fits("point", 3, 8, 12)


def test_point_and_tool_point_std_match_the_spread_of_socket_fits(point_fits):
    results, truths, _ = point_fits
    ratios = []
    for name in truths["points"]:
        xyz = np.array([r.points[name]["xyz"] for r in results])
        std = np.array([r.points[name]["std_m"] for r in results])
        ratios.append(_ratios(xyz, std))
        assert all(all(r.points[name]["identifiable"]) for r in results)
    tips = [r.markers["tool0"] for r in results]
    ratios.append(_ratios(np.array([t["xyz"] for t in tips]), np.array([t["std_m"] for t in tips])))
    _assert_spread(np.concatenate(ratios))


@pytest.mark.parametrize("fits", ["flush_fits", "point_fits"])
def test_touch_residuals_are_the_fits_own_rows(fits, request):
    """The per-row function, before and after, scores the fitted touches as the fit did: the
    same distances, tilt angles and point offsets row by row, and so the same RMS figures."""
    results, _, touched = request.getfixturevalue(fits)
    result = results[-1]
    for moment in MOMENTS:
        rows, own = touch_residuals(result, touched, moment), result.row_residuals[moment]
        if touched.kinds[0] == "point":
            assert np.abs(rows - own).max() < 1e-12
        else:  # a flush row's tilts are taken about another frame of the same plane
            assert np.abs(rows[:, 0] - own[:, 0]).max() < 1e-12
            tilt = np.linalg.norm(rows[:, 1:], axis=1) - np.linalg.norm(own[:, 1:], axis=1)
            assert np.abs(tilt).max() < 1e-12
        figures = contact_residuals(result, touched, moment)
        for kind, rms in figures.items():
            for key, value in rms.items():
                assert abs(value - result.residuals[kind][moment][key]) < 1e-12 * (1 + value)
    before = result.residuals[touched.kinds[0]]["before"]["rms_m"]
    assert before > 10 * result.residuals[touched.kinds[0]]["after"]["rms_m"]
