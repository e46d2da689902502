"""Chen & Yang 1997, Examples 1 and 2, reproduced (tolerances: paper/NOTES.md section 8)."""

import numpy as np
import pytest

from modcal_pin.error_model import ErrorParameters, apply_errors, error_layout
from modcal_pin.identify import IdentifyOptions, identify
from modcal_pin.measurements import MeasurementSet

from conftest import paper_model, paper_preset, to_mm

COMPONENTS = ("dx", "dy", "dz", "rx", "ry", "rz")


def truth_of(case, model):
    """The paper's 'measured' robot: preset errors injected to first order in every dyad, virtual ones too."""
    virtual = [f"joint{i}" for i, t in enumerate(case["joint_types"], start=1) if t not in ("R", "P")]
    layout = error_layout(model, offsets=True, tool=False, fixed_joints=virtual)
    return apply_errors(model, ErrorParameters.from_dict(layout, paper_preset(case)), mode="first_order")


def calibrate(case, offsets):
    model, joint_values = paper_model(case)
    truth = truth_of(case, model)
    q = joint_values(np.array(case["reproduced"]["calibration_poses"]))
    T = truth.frame_placements(q)
    data = MeasurementSet(model.joints, q, T[:, :3, 3], T[:, :3, :3])
    result = identify(model, data, error_layout(model, offsets=offsets, tool=False), IdentifyOptions.paper(), known_base=True, known_marker=True)
    return model, joint_values, truth, result


def max_block_differences(T, paper):
    T, paper = to_mm(T), np.array(paper, dtype=float)
    return np.max(np.abs(T[:3, :3] - paper[:3, :3])), np.abs(T[:3, 3] - paper[:3, 3])


@pytest.mark.parametrize("key", ["example1", "example2"])
def test_nominal_and_measured_poses_match_the_tables(paper_cases, key):
    case = paper_cases[key]
    model, joint_values = paper_model(case)
    q = joint_values(case["q_table"])
    rot, pos = max_block_differences(model.frame_placements(q)[0], case["paper"]["nominal"])
    assert rot <= 1e-6 and pos.max() <= (1e-3 if key == "example1" else 5e-4)
    rot, pos = max_block_differences(truth_of(case, model).frame_placements(q)[0], case["paper"]["measured"])
    assert rot <= 1e-6
    if key == "example1":
        assert pos.max() <= 1e-3
    else:   # Table III's measured y is 0.009 mm off whatever is tried (NOTES section 6)
        assert pos[[0, 2]].max() <= 5e-4 and pos[1] <= 0.01


@pytest.mark.parametrize("offsets,table,pose", [(False, "table1_6param", "calibrated_6param"),
                                                (True, "table1_7param", "calibrated_7param")])
def test_example1_identification(paper_cases, offsets, table, pose):
    case = paper_cases["example1"]
    model, joint_values, truth, result = calibrate(case, offsets)
    assert result.converged and result.iterations in (3, 4) and result.step_norms[-1] < 1e-5
    assert result.step_norms[0] == pytest.approx(0.900, abs=1e-3)
    assert (result.n_parameters, result.n_identifiable) == ((14, 10) if offsets else (12, 10))
    rot, pos = max_block_differences(result.calibrated.frame_placements(joint_values(case["q_table"]))[0],
                                     case["paper"][pose])
    assert rot <= 1e-6 and pos.max() <= 1e-3
    values = result.parameters.as_dict()
    printed = case["paper"][table]
    dq = list(printed["dq"])
    if offsets:
        dq[1] = -dq[1]   # Table I prints dq2 = -0.001000; +0.001000 is right (NOTES section 4, item 7)
    for i, delta in enumerate(printed["delta"], start=1):
        for comp, value in zip(COMPONENTS, delta):
            ours = values[f"joint{i}.{comp}"]
            if comp.startswith("d"):
                assert ours * 1e3 == pytest.approx(value, abs=3e-4), f"joint{i}.{comp}"
            else:
                assert ours == pytest.approx(value, abs=1e-6), f"joint{i}.{comp}"
        if offsets:
            assert values[f"joint{i}.dq"] == pytest.approx(dq[i - 1], abs=1e-6)
    if offsets:   # coupled pairs split equally (minimum norm of the summed first-order steps), as in the paper
        assert values["joint1.rx"] == pytest.approx(values["joint1.dq"], abs=1e-7)
        assert values["joint2.rz"] == pytest.approx(values["joint2.dq"], abs=1e-7) == pytest.approx(0.001, abs=1e-6)


def span(vectors):
    Q, _ = np.linalg.qr(np.array(vectors, dtype=float).T)
    return Q @ Q.T


def paper_null_space(rows, names):
    """NOTES section 7 null vectors ('+1*thx1 +312.5*dx2 ...', mm and rad) as SI vectors in our names."""
    out = []
    for row in rows:
        v = np.zeros(len(names))
        for term in row.split():
            coef, name = term.split("*")
            comp, joint = name[:-1].replace("th", "r"), name[-1]
            scale = 1e-3 if comp in ("dx", "dy", "dz") else 1.0
            v[names.index(f"joint{joint}.{comp}")] = float(coef) * scale
        out.append(v)
    return out


@pytest.mark.parametrize("offsets,key", [(False, "6param"), (True, "7param")])
def test_example1_unidentifiable_combinations_match_the_notes(paper_cases, offsets, key):
    case = paper_cases["example1"]
    *_, result = calibrate(case, offsets)
    names = list(result.layout.names)
    ours = [[dict(c.coefficients).get(n, 0.0) for n in names] for c in result.unidentifiable]
    theirs = paper_null_space(case["identifiability"][key]["null_space_rref"], names)
    assert np.allclose(span(ours), span(theirs), atol=1e-6)
    if not offsets:
        assert [c.text for c in result.unidentifiable] == ["joint1.dx + joint2.dy",
                                                           "joint1.rx + 0.3125*joint2.dx + joint2.ry"]


def test_example2_identification(paper_cases):
    case = paper_cases["example2"]
    model, joint_values, truth, result = calibrate(case, offsets=False)
    assert result.converged and result.iterations in (3, 4) and result.step_norms[-1] < 1e-5
    assert (result.n_parameters, result.n_identifiable) == (24, 18)   # virtual dyads 2 and 4 fixed
    rot, pos = max_block_differences(result.calibrated.frame_placements(joint_values(case["q_table"]))[0],
                                     case["paper"]["calibrated_6param"])
    # the paper's pose set is unknown: its calibrated pose is matched to ~5e-5 rad and 0.05 mm (NOTES section 8)
    assert rot <= 6e-5 and pos.max() <= 0.05
    values = result.parameters.as_dict()
    assert values["joint5.rz"] == pytest.approx(values["joint6.rz"], abs=1e-6)   # equal split, paper: 0.002034 both
    assert values["joint5.rz"] == pytest.approx(0.002034, abs=2e-6)


@pytest.mark.parametrize("key", ["example1", "example2"])
def test_two_orders_of_magnitude_more_accurate(paper_cases, key):
    case = paper_cases[key]
    model, joint_values, truth, result = calibrate(case, offsets=False)
    rng = np.random.default_rng(1)
    types = [t for t in case["joint_types"] if t in ("R", "P")]
    q = np.column_stack([rng.uniform(0, 0.2, 200) if t == "P" else rng.uniform(-np.pi, np.pi, 200) for t in types])
    errors = [np.linalg.norm(m.frame_placements(q)[:, :3, 3] - truth.frame_placements(q)[:, :3, 3], axis=1).mean()
              for m in (model, result.calibrated)]
    assert errors[0] / errors[1] > 100
