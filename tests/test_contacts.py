"""Contacts without a tracker: the residuals' Jacobians against finite differences, touch sets
checked, and a robot fitted from flush contacts with its tool point and planes."""

import json

import numpy as np
import pytest

from modcal_pin import IdentifyOptions, error_layout, load_calibration, load_model
from modcal_pin.cli import main
from modcal_pin.engine.contact_fit import ContactProblem, contact_residuals, identify_contacts
from modcal_pin.engine.contact_parameterisation import (
    ContactParameterisation,
    KnownTargets,
    plane_frame,
)
from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.engine.parameterisation import State, composed
from modcal_pin.exceptions import InvalidValueError, ModcalError
from modcal_pin.measurements.contact_files import contacts_text, read_contacts
from modcal_pin.measurements.contacts import ContactSet
from modcal_pin.planning.contact_campaign import Campaign, contact_campaign
from modcal_pin.planning.simulate import random_errors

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
    T, off = composed(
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
        plus = residuals(*composed(T, off, step, layout, False))[1].residuals
        minus = residuals(*composed(T, off, -step, layout, False))[1].residuals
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


def test_flush_contacts_calibrate_a_ur10_to_the_noise_and_name_what_they_cannot_see():
    """3 planes x 30 flush touches (0.02 mm, 0.1 mrad): held-out contacts at the noise, the
    tool's offset within the planes and its length against the planes' heights named, and no
    joint origin pulled far (the degenerate minimum of flush-only data is not reached)."""
    rng = np.random.default_rng(4)
    model = load_model("ur10", ["tool0"])
    layout = error_layout(model)
    truth = apply_errors(model, random_errors(layout, rng, 1e-3, 1e-3, 0.0))
    campaign = Campaign("flush", 3, 40, 2e-5, 1e-4, (0.01, -0.01, 0.08))
    contacts, targets = contact_campaign(truth, campaign, rng)
    fitted = contacts.subset([r for r in range(120) if r % 40 < 30])
    held = contacts.subset([r for r in range(120) if r % 40 >= 30])
    result = identify_contacts(ContactProblem(model, fitted, layout))
    after = contact_residuals(result, held)["flush"]
    assert after["rms_m"] < 1.3 * 2e-5 and after["rms_rad"] < 1.3 * np.sqrt(2) * 1e-4
    words = [c.text for c in result.unidentifiable]
    assert "tip:tool0.dx" in words and "tip:tool0.dy" in words
    assert any(
        w.startswith(("tip:tool0.dz", "-tip:tool0.dz")) and "plane:P1.dz" in w for w in words
    )
    for name, plane in targets["planes"].items():
        assert (
            np.degrees(np.arccos(abs(np.dot(result.planes[name]["normal"], plane["normal"])))) < 0.1
        )
    moves = [np.linalg.norm(result.fit.parameters.block(k)[:3]) for k in range(len(layout.blocks))]
    assert max(moves) < 10e-3


def test_fixed_points_recover_every_parameter_they_see(tmp_path):
    """4 sockets x 12 orientations on a Panda: every parameter the data see within 3.5 std."""
    rng = np.random.default_rng(5)
    model = load_model("panda", ["panda_hand_tcp"])
    layout = error_layout(model)
    errors = random_errors(layout, rng, 1e-3, 1e-3, 0.0)
    truth = apply_errors(model, errors)
    contacts, targets = contact_campaign(truth, Campaign("point", 4, 12, 2e-5), rng)
    result = identify_contacts(ContactProblem(model, contacts, layout))
    seen = result.fit.identifiable
    assert seen.sum() >= 5
    z = np.abs(result.fit.parameters.values - errors.values)[seen] / result.fit.std[seen]
    assert z.max() < 3.5
    assert set(result.points) == set(targets["points"])  # (their positions take the base's errors)
    text = tmp_path / "points.csv"
    text.write_text(contacts_text(contacts))
    again = read_contacts(text)
    assert again.targets == contacts.targets and np.array_equal(
        again.joint_values, contacts.joint_values
    )


def test_the_command_line_simulates_and_calibrates_contacts(tmp_path, capsys):
    train, held, out, report = (tmp_path / n for n in ("t.csv", "v.csv", "c.urdf", "r.json"))
    assert main(["simulate", "ur10", "--tool", "tool0", "--contacts", "distance", "--targets", "2",
                 "--poses", "25", "--validation-poses", "5", "--validation-out", str(held),
                 "-o", str(train), "--noise-mm", "0.01", "--seed", "3"]) == 0  # fmt: skip
    overlay = tmp_path / "o.yaml"
    assert main(["calibrate", "ur10", str(train), "--tool", "tool0", "--validate", str(held),
                 "-o", str(out), "--report", str(report),
                 "--overlay", str(overlay)]) == 0  # fmt: skip
    assert set(load_calibration(overlay).origins) == set(load_calibration(report).origins)
    printed = capsys.readouterr().out
    assert "distance contacts: RMS distance" in printed and "held out" in printed
    found = json.loads(report.read_text())
    assert found["validation"]["after"]["contacts"]["distance"]["rms_m"] < 3e-5
    assert set(found["calibrated_origins"]) and out.exists()
    bad = tmp_path / "bad.csv"
    lines = train.read_text().splitlines(keepends=True)
    bad.write_text(
        "".join(line for line in lines if not line.startswith("distance,D1.1,")) + lines[1]
    )
    code = main(["calibrate", "ur10", str(bad), "--tool", "tool0", "-o", str(tmp_path / "x.urdf")])
    err = capsys.readouterr().err.strip()
    assert code == 1 and "distance pair 'D1.1' has 1 row(s)" in err and len(err.splitlines()) == 1
    assert main(["calibrate", "ur10", str(train), "--tool", "tool0", "--plane", "T=0,0,0,1"]) == 1
    assert "the normal is zero" in capsys.readouterr().err
    assert main(["cross-validate", "ur10", str(train), "--tool", "tool0"]) == 1
    assert "is a contact file" in capsys.readouterr().err
    assert main(["report", str(report), "-o", str(tmp_path / "page.html")]) == 0
    assert '<figure id="residuals-by-touch-distance">' in (tmp_path / "page.html").read_text()
    assert not (tmp_path / "x.urdf").exists()
