"""Contacts without a tracker: the residuals' Jacobians against finite differences, touch sets
checked, and a robot fitted from flush contacts with its tool point and planes."""

import numpy as np
import pytest

from modcal_pin import IdentifyOptions, error_layout, load_model
from modcal_pin.engine.contact_parameterisation import (
    ContactParameterisation,
    KnownTargets,
    plane_frame,
)
from modcal_pin.engine.parameterisation import State
from modcal_pin.engine.solver import _compose
from modcal_pin.exceptions import InvalidValueError, ModcalError
from modcal_pin.measurements.contacts import ContactSet

KINDS = ["plane"] * 3 + ["flush"] * 3 + ["point"] * 4 + ["distance"] * 2
TARGETS = ["A"] * 3 + ["B"] * 3 + ["S"] * 4 + ["D"] * 2
AXES = [""] * 3 + ["z", "-x", "y"] + [""] * 6
LENGTHS = [np.nan] * 10 + [0.3, 0.3]


NONE_KNOWN = KnownTargets({}, {})


def mixed_contacts(model, rng, known=NONE_KNOWN):
    values = rng.uniform(-3, 3, (len(KINDS), model.n_joints))
    contacts = ContactSet(model.joints, values, KINDS, TARGETS, AXES, np.array(LENGTHS))
    layout = error_layout(model, offsets=True)
    return ContactParameterisation(model, contacts, layout, IdentifyOptions(), False, known)


@pytest.mark.parametrize("known", [False, True])
@pytest.mark.parametrize("base", [None, "shoulder_link"])
def test_contact_jacobians_match_finite_differences(known, base):
    """Every kind, every parameter (robot, tool point, planes, points), at a perturbed robot and
    targets away from the touches (nonzero residuals)."""
    model = load_model("ur10", ["tool0"]).seen_from(base)
    rng = np.random.default_rng(0)
    targets = KnownTargets({"A": ([0.2, 0.3, 1.0], 0.4)}, {"S": [0.1, 0.5, 0.2]})
    param = mixed_contacts(model, rng, targets if known else NONE_KNOWN)
    layout = param.layout
    T0 = param.nominal_transforms.copy()
    for k in param.target_blocks.values():
        if layout.blocks[k].kind == "plane":
            T0[k] = plane_frame(rng.normal(size=3), 0.3, np.zeros(3))
        else:
            T0[k][:3, 3] = rng.normal(0, 0.5, 3)
    T, off = _compose(
        T0, np.zeros(len(layout.blocks)), rng.normal(0, 1e-2, layout.size), layout, False
    )

    def residuals(T, off):
        model = param.build(T, off, True)
        return model, param.evaluate(model, T, off)

    model_at, lin = residuals(T, off)
    assert np.abs(lin.residuals).max() > 1e-3
    rows = len(KINDS)
    analytic = param.jacobian(
        State(T, off, model_at, lin), slice(0, rows), np.zeros((layout.size, 3, rows))
    )
    numeric = np.zeros_like(analytic)
    for i in range(layout.size):
        step = np.zeros(layout.size)
        step[i] = 1e-6
        plus = residuals(*_compose(T, off, step, layout, False))[1].residuals
        minus = residuals(*_compose(T, off, -step, layout, False))[1].residuals
        numeric[:, :, i] = -(plus - minus) / 2e-6  # the prediction's: residual = target - it
    assert np.abs(analytic - numeric).max() < 1e-8 * max(1.0, np.abs(numeric).max())
    weights = param.residual_weights(1e-4, 1e-3)
    assert np.all((weights == 0) <= (np.abs(analytic).max(axis=2) == 0))  # unused: no equation


def test_touch_sets_are_checked():
    joints, values = ("a",), np.zeros((3, 1))
    with pytest.raises(InvalidValueError, match="target 'T' is used with two kinds"):
        ContactSet(joints, values, ("plane", "point", "point"), ("T", "T", "T"))
    with pytest.raises(InvalidValueError, match=r"flush axis 'w' is not a unit axis name"):
        ContactSet(joints, values, ("flush",) * 3, ("P",) * 3, ("z", "w", "z"))
    with pytest.raises(InvalidValueError, match=r"distance pair 'D' has 1 row\(s\) \(\[3\]\)"):
        ContactSet(joints, values, ("plane", "plane", "distance"), ("P", "P", "D"), (), [0, 0, 1.0])
    with pytest.raises(InvalidValueError, match="fixed point 'S' is touched 2 time"):
        ContactSet(joints, values, ("point", "point", "plane"), ("S", "S", "P"))
    with pytest.raises(InvalidValueError, match="kind 'edge'"):
        ContactSet(joints, values, ("edge",) * 3, ("P",) * 3)


def test_a_point_touched_without_turning_the_tool_is_refused():
    model = load_model("ur10", ["tool0"])
    values = np.tile(np.random.default_rng(1).uniform(-2, 2, 6), (4, 1))
    values[:, 0] += [0.0, 0.01, 0.02, 0.5]  # only the last one turns the tool by much
    contacts = ContactSet(model.joints, values, ("point",) * 4, ("S",) * 4)
    with pytest.raises(ModcalError, match="fixed point 'S'.*2 distinct orientation"):
        ContactParameterisation(
            model, contacts, error_layout(model), IdentifyOptions(), False, KnownTargets({}, {})
        )
