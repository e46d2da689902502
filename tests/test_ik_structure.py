"""The analytic-IK axis structure: nominal relations found, deviations measured exactly, and the
calibrated deviations of a UR10e-style arm within 3 std of the truth's."""

from __future__ import annotations

import numpy as np
import pytest
from test_ros_xacro import UR_XACRO

from modcal_pin.engine.error_geometry import ErrorParameters, apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, identify
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.ros.ik_structure import axis_relations, nominal_relations, structure_summary
from modcal_pin.ros.xacro_input import load_xacro

UR_RELATIONS = [
    ("shoulder_pan_joint", "shoulder_lift_joint", "intersecting"),
    ("shoulder_pan_joint", "shoulder_lift_joint", "perpendicular"),
    ("shoulder_lift_joint", "elbow_joint", "parallel"),
    ("elbow_joint", "wrist_1_joint", "parallel"),
    ("wrist_1_joint", "wrist_2_joint", "intersecting"),
    ("wrist_1_joint", "wrist_2_joint", "perpendicular"),
    ("wrist_2_joint", "wrist_3_joint", "intersecting"),
    ("wrist_2_joint", "wrist_3_joint", "perpendicular"),
]


@pytest.fixture(scope="module")
def ur10e():
    return load_xacro(UR_XACRO, ["tool0"], {"ur_type": "ur10e"})


def test_the_ur_structure_is_found(ur10e):
    names = ur10e.structure.joint_names
    assert [(names[p], names[c], kind) for p, c, kind in nominal_relations(ur10e)] == UR_RELATIONS


def test_deviations_are_measured_exactly(ur10e):
    """One known error each: a tilt of the elbow's origin about x breaks the lift/elbow parallelism
    by exactly that angle; a shift of wrist_2's origin along the common normal moves the axes apart
    by exactly that distance; a tilt of wrist_3's origin about z breaks the right angle by it."""
    layout = error_layout(ur10e, offsets=False, tool=False)
    cases = {
        "elbow_joint.rx": ("elbow_joint", "parallel", 1.3e-3),
        "wrist_2_joint.dx": ("wrist_2_joint", "intersecting", 0.7e-3),
        "wrist_3_joint.rx": ("wrist_3_joint", "perpendicular", -0.9e-3),
    }
    for parameter, (child, kind, size) in cases.items():
        values = np.zeros(layout.size)
        values[layout.index(parameter)] = size
        moved = apply_errors(ur10e, ErrorParameters(layout, values))
        found = {(r.child, r.relation): r for r in axis_relations(ur10e, moved)}
        assert abs(abs(found[child, kind].calibrated) - abs(size)) < 1e-12, parameter
        others = [r for key, r in found.items() if key != (child, kind)]
        assert all(abs(r.calibrated) < 1e-12 for r in others), parameter


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_calibrated_deviations_are_the_truths_within_3_std(ur10e, seed):
    """Simulated errors (1 mm, 1 mrad, joint offsets), 60 poses: each relation's calibrated
    deviation is within 3 std of the true robot's; most are far above their std (broken for a
    solver)."""
    rng = np.random.default_rng(seed)
    truth_layout = error_layout(ur10e, offsets=True, tool=True)
    truth = apply_errors(ur10e, random_errors(truth_layout, rng, 1e-3, 1e-3, 1e-3))
    data = simulate_measurements(
        truth, random_configurations(ur10e, 60, rng), rng, "pose", 5e-5, 1e-4
    )
    result = identify(
        Problem(
            ur10e,
            data,
            error_layout(ur10e, offsets=False, tool=True),
            known_base=True,
            known_marker=True,
        ),
        IdentifyOptions(noise_m=5e-5, noise_rad=1e-4),
    )
    calibrated, true = (
        axis_relations(ur10e, result.fit.calibrated, result),
        axis_relations(ur10e, truth),
    )
    assert [(r.parent, r.child, r.relation) for r in calibrated] == UR_RELATIONS
    for ours, theirs in zip(calibrated, true):
        assert abs(ours.calibrated - theirs.calibrated) <= 3 * ours.std, (ours, theirs.calibrated)
        assert abs(ours.nominal) < 1e-12
    broken = sum(r.broken for r in calibrated)
    assert broken >= 6 and structure_summary(calibrated).startswith(
        f"analytic IK: {broken} of 8 nominal axis"
    )
    assert structure_summary(axis_relations(ur10e, ur10e, result)) is None
