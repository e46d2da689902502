"""Every Jacobian against central finite differences, and Pinocchio's regressor against the paper's eq. 30."""

import numpy as np
import pytest

from modcal_pin.errors import ErrorGeometry, ErrorParameters, error_layout
from modcal_pin.kinematics import Linearizer
from modcal_pin.measurements import MeasurementSet
from modcal_pin.model import from_urdf_text
from modcal_pin.spatial import error_transform, log6, relative

from conftest import arm, paper_model
from test_model import TWO_BRANCHES

EPS = 1e-6


def setup(model, seed, first_order=False, scale=1e-2, **layout_options):
    rng = np.random.default_rng(seed)
    layout = error_layout(model, **layout_options)
    geometry = ErrorGeometry(model, layout)
    x = ErrorParameters(layout, rng.normal(0, scale, layout.size))
    T, off = geometry.transforms(x, "first_order" if first_order else "rigid"), geometry.offsets(x)
    current = geometry.build(T, off, rigid=not first_order)
    lo, hi = model.joint_limits()
    values = rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3), (6, model.n_joints))
    frame_index = np.arange(6) % len(model.frames)
    poses = current.frame_placements(values, frame_index)
    frames = tuple(model.frames[i] for i in frame_index) if len(model.frames) > 1 else ()
    data = MeasurementSet(model.joints, values, poses[:, :3, 3], poses[:, :3, :3], frames)
    base_index = next((k for k, b in enumerate(layout.blocks) if b.kind == "base"), None)
    return geometry, data, T, off, base_index


def numeric_jacobian(geometry, data, T, off, measure, frame, first_order):
    layout = geometry.layout
    frame_index = data.frame_index_for(geometry.model.frames)
    values = data.values_for(geometry.model.joints)

    def predict(i, step):
        T2, off2 = T.copy(), off.copy()
        k = next(k for k, sl in enumerate(layout.slices) if sl.start <= i < sl.stop)
        c = i - layout.slices[k].start
        if c < 6:
            e = np.zeros(6)
            e[c] = step
            T2[k] = T2[k] @ error_transform(e, first_order)
        else:
            off2[k] += step
        return geometry.build(T2, off2, rigid=not first_order).frame_placements(values, frame_index)

    P0 = geometry.build(T, off, rigid=not first_order).frame_placements(values, frame_index)
    k = 6 if measure == "pose" else 3
    J = np.zeros((len(values), k, layout.size))
    for i in range(layout.size):
        plus, minus = predict(i, EPS), predict(i, -EPS)
        for n in range(len(values)):
            if measure == "position":
                J[n, :, i] = (plus[n, :3, 3] - minus[n, :3, 3]) / (2 * EPS)
            elif frame == "local":
                J[n, :, i] = (log6(relative(P0[n], plus[n])) - log6(relative(P0[n], minus[n]))) / (2 * EPS)
            else:
                J[n, :, i] = (log6(plus[n] @ np.linalg.inv(P0[n])) - log6(minus[n] @ np.linalg.inv(P0[n]))) / (2 * EPS)
    return J


CASES = {
    "ur10 + tool + base": (lambda: arm("ur10"), dict(offsets=True, tool=True, base=True)),
    "kinova (continuous)": (lambda: arm("kinova"), dict(offsets=True, tool=True)),
    "tiago (prismatic, fixed joints)": (lambda: arm("tiago_no_hand"), dict(offsets=True, tool=True, base=True)),
    "tree, two frames": (lambda: from_urdf_text(TWO_BRANCHES, ["tip_b", "tip_c"]), dict(offsets=True, tool=True, base=True)),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("measure,frame", [("pose", "local"), ("pose", "world"), ("position", "local")])
@pytest.mark.parametrize("jacobian", ["regressor", "adjoint"])
def test_jacobian_matches_finite_differences(case, measure, frame, jacobian):
    make, options = CASES[case]
    geometry, data, T, off, base_index = setup(make(), seed=len(case), **options)
    lin = Linearizer(geometry, data, measure, frame, jacobian)
    current = geometry.build(T, off)
    analytic = lin.evaluate(current, off, None if base_index is None else T[base_index]).jacobian
    numeric = numeric_jacobian(geometry, data, T, off, measure, frame, False)
    assert np.max(np.abs(analytic - numeric)) < 1e-8


@pytest.mark.parametrize("scale", [1e-3, 1e-4])
def test_first_order_model_jacobian_matches_finite_differences(paper_cases, scale):
    """On the paper's non-rigid (first-order) models eq. 30 is exact only to first order in the
    accumulated non-orthonormality, so the mismatch must shrink in proportion to the errors."""
    model, _ = paper_model(paper_cases["example2"])
    geometry, data, T, off, _ = setup(model, 5, first_order=True, scale=scale, offsets=True, tool=False)
    lin = Linearizer(geometry, data, "pose", "world", "adjoint")
    analytic = lin.evaluate(geometry.build(T, off, rigid=False), off).jacobian
    numeric = numeric_jacobian(geometry, data, T, off, "pose", "world", True)
    assert np.max(np.abs(analytic - numeric)) < 0.1 * scale


@pytest.mark.parametrize("name", ["ur10", "panda", "tiago_no_hand", "kinova"])
@pytest.mark.parametrize("frame", ["local", "world"])
def test_regressor_equals_the_papers_adjoint_form(name, frame):
    geometry, data, T, off, base_index = setup(arm(name), seed=11, offsets=True, tool=True, base=True)
    current = geometry.build(T, off)
    base = T[base_index]
    by_regressor = Linearizer(geometry, data, "pose", frame, "regressor").evaluate(current, off, base).jacobian
    by_adjoint = Linearizer(geometry, data, "pose", frame, "adjoint").evaluate(current, off, base).jacobian
    assert np.max(np.abs(by_regressor - by_adjoint)) < 1e-12


def test_residuals_are_zero_on_exact_data_and_match_the_definition():
    geometry, data, T, off, base_index = setup(arm("ur10"), seed=2, offsets=True, tool=True, base=True)
    current = geometry.build(T, off)
    lin = Linearizer(geometry, data, "pose", "local", "regressor")
    assert np.max(np.abs(lin.evaluate(current, off, T[base_index]).residuals)) < 1e-14
    nominal = geometry.model
    r = lin.evaluate(nominal, np.zeros_like(off), None, with_jacobian=False).residuals
    P = nominal.frame_placements(data.values_for(nominal.joints))
    expected = np.array([log6(relative(P[n], data.transforms[n])) for n in range(len(data))])
    assert np.allclose(r, expected, atol=1e-15)
    pos = Linearizer(geometry, data, "position").evaluate(nominal, np.zeros_like(off), with_jacobian=False)
    assert np.allclose(pos.residuals, data.positions - P[:, :3, 3])
