"""Every Jacobian against central finite differences, and Pinocchio's regressor against the paper's
eq. 30."""

import numpy as np
import pytest
from conftest import arm, paper_model
from test_model import TWO_BRANCHES

from modcal_pin.engine.error_geometry import ErrorGeometry, ErrorParameters
from modcal_pin.engine.error_model import compliance_blocks, error_layout, registration_blocks
from modcal_pin.engine.registration import Registration
from modcal_pin.engine.residuals import Linearizer
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import error_transform, log6, relative

EPS = 1e-6


def setup(
    model,
    seed,
    first_order=False,
    scale=1e-2,
    registration=False,
    translation_only=False,
    **layout_options,
):
    """A perturbed state (block transforms T, offsets), exact measurements of it, and the layout's
    registration (device frame and one marker per measured frame when ``registration``)."""
    rng = np.random.default_rng(seed)
    layout = error_layout(model, **layout_options)
    if registration:
        layout = registration_blocks(
            layout, model.frames, base=True, translation_only=translation_only
        )
    geometry = ErrorGeometry(model, layout)
    x = ErrorParameters(layout, rng.normal(0, scale, layout.size))
    T, off = geometry.transforms(x, "first_order" if first_order else "rigid"), geometry.offsets(x)
    lo, hi = model.joint_limits()
    values = rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3), (6, model.n_joints))
    frame_index = np.arange(6) % len(model.frames)
    frames = tuple(model.frames[i] for i in frame_index) if len(model.frames) > 1 else ()
    probe = MeasurementSet(model.joints, values, np.zeros((6, 3)), None, frames)
    poses = prediction(geometry, probe, T, off, first_order)
    data = MeasurementSet(model.joints, values, poses[:, :3, 3], poses[:, :3, :3], frames)
    return geometry, data, T, off


def registration_of(geometry, T) -> Registration:
    blocks = geometry.layout.blocks
    base = next((T[k] for k, b in enumerate(blocks) if b.kind == "base"), np.eye(4))
    markers = {b.name: T[k] for k, b in enumerate(blocks) if b.kind == "marker"}
    keys = geometry.model.frames
    return Registration(base, keys, [markers.get(key, np.eye(4)) for key in keys])


def prediction(geometry, data, T, off, first_order=False):
    """What the device measures: T_device_base FK T_frame_marker, by plain model building."""
    keys, point_index = data.point_keys(geometry.model.frames)
    poses = geometry.build(T, off, rigid=not first_order).frame_placements(
        data.values_for(geometry.model.joints), data.frame_index_for(geometry.model.frames)
    )
    return registration_of(geometry, T).predict(poses, point_index)


def numeric_jacobian(geometry, data, T, off, measure, frame, first_order):
    layout = geometry.layout

    def predict(i, step):
        T2, off2 = T.copy(), off.copy()
        k = next(k for k, sl in enumerate(layout.slices) if sl.start <= i < sl.stop)
        c = i - layout.slices[k].start
        if layout.blocks[k].components[c] != "dq":
            e = np.zeros(6)
            e[c] = step
            T2[k] = T2[k] @ error_transform(e, first_order)
        else:
            off2[k] += step
        return prediction(geometry, data, T2, off2, first_order)

    P0 = prediction(geometry, data, T, off, first_order)
    k = 6 if measure == "pose" else 3
    J = np.zeros((len(data), k, layout.size))
    for i in range(layout.size):
        plus, minus = predict(i, EPS), predict(i, -EPS)
        for n in range(len(data)):
            if measure == "position":
                J[n, :, i] = (plus[n, :3, 3] - minus[n, :3, 3]) / (2 * EPS)
            elif frame == "local":
                J[n, :, i] = (log6(relative(P0[n], plus[n])) - log6(relative(P0[n], minus[n]))) / (
                    2 * EPS
                )
            else:
                J[n, :, i] = (
                    log6(plus[n] @ np.linalg.inv(P0[n])) - log6(minus[n] @ np.linalg.inv(P0[n]))
                ) / (2 * EPS)
    return J


CASES = {
    "ur10 + tool + registration": (
        lambda: arm("ur10"),
        dict(offsets=True, tool=True, registration=True),
    ),
    "kinova (continuous)": (lambda: arm("kinova"), dict(offsets=True, tool=True)),
    "tiago (prismatic, fixed joints)": (
        lambda: arm("tiago_no_hand"),
        dict(offsets=True, tool=True, registration=True),
    ),
    "tree, two frames": (
        lambda: from_urdf_text(TWO_BRANCHES, ["tip_b", "tip_c"]),
        dict(offsets=True, tool=True, registration=True),
    ),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize(
    "measure,frame", [("pose", "local"), ("pose", "world"), ("position", "local")]
)
@pytest.mark.parametrize("jacobian", ["regressor", "adjoint"])
def test_jacobian_matches_finite_differences(case, measure, frame, jacobian):
    make, options = CASES[case]
    translation_only = measure == "position" and options.get("registration", False)
    geometry, data, T, off = setup(
        make(), seed=len(case), translation_only=translation_only, **options
    )
    lin = Linearizer(geometry, data, measure, frame, jacobian)
    current = geometry.build(T, off)
    analytic = lin.evaluate(current, off, registration_of(geometry, T)).jacobian
    numeric = numeric_jacobian(geometry, data, T, off, measure, frame, False)
    assert np.max(np.abs(analytic - numeric)) < 1e-8


@pytest.mark.parametrize("scale", [1e-3, 1e-4])
def test_first_order_model_jacobian_matches_finite_differences(paper_cases, scale):
    """On the paper's non-rigid (first-order) models eq. 30 is exact only to first order in the
    accumulated non-orthonormality, so the mismatch must shrink in proportion to the errors."""
    model, _ = paper_model(paper_cases["example2"])
    geometry, data, T, off = setup(
        model, 5, first_order=True, scale=scale, offsets=True, tool=False
    )
    lin = Linearizer(geometry, data, "pose", "world", "adjoint")
    analytic = lin.evaluate(geometry.build(T, off, rigid=False), off).jacobian
    numeric = numeric_jacobian(geometry, data, T, off, "pose", "world", True)
    assert np.max(np.abs(analytic - numeric)) < 0.1 * scale


@pytest.mark.parametrize("name", ["ur10", "panda", "tiago_no_hand", "kinova"])
@pytest.mark.parametrize("frame", ["local", "world"])
def test_regressor_equals_the_papers_adjoint_form(name, frame):
    geometry, data, T, off = setup(arm(name), seed=11, offsets=True, tool=True, registration=True)
    current = geometry.build(T, off)
    base = registration_of(geometry, T)
    by_regressor = (
        Linearizer(geometry, data, "pose", frame, "regressor").evaluate(current, off, base).jacobian
    )
    by_adjoint = (
        Linearizer(geometry, data, "pose", frame, "adjoint").evaluate(current, off, base).jacobian
    )
    assert np.max(np.abs(by_regressor - by_adjoint)) < 1e-12


def test_residuals_are_zero_on_exact_data_and_match_the_definition():
    geometry, data, T, off = setup(arm("ur10"), seed=2, offsets=True, tool=True, registration=True)
    current = geometry.build(T, off)
    lin = Linearizer(geometry, data, "pose", "local", "regressor")
    assert (
        np.max(np.abs(lin.evaluate(current, off, registration_of(geometry, T)).residuals)) < 1e-14
    )
    nominal = geometry.model
    r = lin.evaluate(nominal, np.zeros_like(off), None, with_jacobian=False).residuals
    P = nominal.frame_placements(data.values_for(nominal.joints))
    expected = np.array([log6(relative(P[n], data.transforms[n])) for n in range(len(data))])
    assert np.allclose(r, expected, atol=1e-15)
    pos = Linearizer(geometry, data, "position").evaluate(
        nominal, np.zeros_like(off), with_jacobian=False
    )
    assert np.allclose(pos.residuals, data.positions - P[:, :3, 3])


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("frame", ["local", "world"])
def test_pose_rotation_rows_are_the_translation_rows_times_psi(case, frame):
    """The finite-difference Jacobian's rotation rows are its translation rows times the
    geometry's ``psi``, the structure the reduction uses to form the normal equations of both
    halves from one."""
    make, options = CASES[case]
    geometry, data, T, off = setup(make(), seed=3 + len(case), **options)
    psi = geometry.rotation_rows()
    numeric = numeric_jacobian(geometry, data, T, off, "pose", frame, False)
    assert psi is not None and np.any(psi)
    assert np.max(np.abs(numeric[:, 3:] - numeric[:, :3] @ psi)) < 1e-8


def test_compliance_columns_have_no_rotation_rows_of_that_form():
    model = arm("ur10")
    layout = compliance_blocks(error_layout(model), model.joints[1:3])
    assert ErrorGeometry(model, layout).rotation_rows() is None


@pytest.mark.parametrize("case", list(CASES))
def test_the_aligned_jacobian_is_the_local_one_rotated_by_the_prediction(case):
    """``Linearizer.aligned_view``: each row's finite-difference Jacobian (local residuals) rotated
    by its prediction's rotation, the Jacobian of the residuals rotated alike."""
    make, options = CASES[case]
    geometry, data, T, off = setup(make(), seed=7 + len(case), **options)
    lin = Linearizer(geometry, data, "pose", "local", "adjoint")
    current, registration = geometry.build(T, off), registration_of(geometry, T)
    at = lin.evaluate(current, off, registration, with_jacobian=False)
    aligned = lin.aligned_view()
    analytic = aligned.jacobian(current, off, registration, poses=at.poses)
    R = at.predicted[:, :3, :3]
    numeric = numeric_jacobian(geometry, data, T, off, "pose", "local", False)
    rotated = np.concatenate([R @ numeric[:, :3], R @ numeric[:, 3:]], axis=1)
    assert np.max(np.abs(analytic - rotated)) < 1e-8
    nominal = geometry.nominal_transforms
    far = lin.evaluate(
        geometry.build(nominal, 0 * off), 0 * off, registration_of(geometry, nominal)
    )
    R, local, residuals = far.predicted[:, :3, :3], far.residuals, aligned.aligned_residuals(far)
    assert np.max(np.abs(local)) > 1e-4
    assert np.allclose(residuals[:, 3:], np.einsum("nij,nj->ni", R, local[:, 3:]), atol=1e-15)
    assert np.allclose(np.linalg.norm(residuals, axis=1), np.linalg.norm(local, axis=1))
