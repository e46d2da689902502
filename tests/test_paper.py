"""Chen & Yang 1997, Examples 1 and 2, reproduced.

Tolerances: the paper prints rotations with 6 decimals and positions with 3 decimals of a
millimetre, so Example 1 and the nominal and measured poses are checked to 1e-6 and 1e-3 mm.
Example 2's calibration pose set is not printed, and its calibrated pose and identified
parameters can only be matched to the spread that the choice of poses causes. See the tests
below and README, "The paper, reproduced"; the equations are in docs/math.md.
"""

import numpy as np
import pytest
from conftest import paper_model, paper_preset, to_mm

from modcal_pin.engine.error_geometry import ErrorParameters, apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, identify
from modcal_pin.measurements.measurement_set import MeasurementSet

COMPONENTS = ("dx", "dy", "dz", "rx", "ry", "rz")


def truth_of(case, model):
    """The paper's 'measured' robot: preset errors injected to first order in every dyad, virtual
    ones too."""
    virtual = [
        f"joint{i}" for i, t in enumerate(case["joint_types"], start=1) if t not in ("R", "P")
    ]
    layout = error_layout(model, offsets=True, tool=False, fixed_joints=virtual)
    return apply_errors(
        model, ErrorParameters.from_dict(layout, paper_preset(case)), mode="first_order"
    )


def calibrate(case, offsets):
    model, joint_values = paper_model(case)
    truth = truth_of(case, model)
    q = joint_values(np.array(case["reproduced"]["calibration_poses"]))
    T = truth.frame_placements(q)
    data = MeasurementSet(model.joints, q, T[:, :3, 3], T[:, :3, :3])
    result = identify(
        Problem(
            model,
            data,
            error_layout(model, offsets=offsets, tool=False),
            known_base=True,
            known_marker=True,
        ),
        IdentifyOptions.paper(),
    )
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
    rot, pos = max_block_differences(
        truth_of(case, model).frame_placements(q)[0], case["paper"]["measured"]
    )
    assert rot <= 1e-6
    if key == "example1":
        assert pos.max() <= 1e-3
    else:
        # Table III's measured y (183.145) is 0.0092 mm from ours (183.1358); x and z match
        # to 7e-5 mm
        assert pos[[0, 2]].max() <= 5e-4 and pos[1] <= 0.01


@pytest.mark.parametrize(
    "offsets,table,pose",
    [(False, "table1_6param", "calibrated_6param"), (True, "table1_7param", "calibrated_7param")],
)
def test_example1_identification(paper_cases, offsets, table, pose):
    case = paper_cases["example1"]
    model, joint_values, truth, result = calibrate(case, offsets)
    assert (
        result.convergence.converged
        and result.convergence.iterations in (3, 4)
        and result.convergence.step_norms[-1] < 1e-5
    )
    assert result.convergence.step_norms[0] == pytest.approx(0.900, abs=1e-3)
    assert (result.fit.n_parameters, result.statistics.n_identifiable) == (
        (14, 10) if offsets else (12, 10)
    )
    rot, pos = max_block_differences(
        result.fit.calibrated.frame_placements(joint_values(case["q_table"]))[0],
        case["paper"][pose],
    )
    assert rot <= 1e-6 and pos.max() <= 1e-3
    values = result.fit.parameters.as_dict()
    printed = case["paper"][table]
    dq = list(printed["dq"])
    if offsets:
        # Table I prints dq2 = -0.001000; +0.001000 is right. The minimum-norm solution splits the
        # coupled pair (rz2, dq2) equally, 0.001 each, summing to the preset rz2 = 0.002. With
        # +0.001 the paper's own Table I values reproduce its 7-parameter calibrated pose to 7.5e-7
        # in rotation; with -0.001 they miss by 1.7e-3.
        dq[1] = -dq[1]
    for i, delta in enumerate(printed["delta"], start=1):
        for comp, value in zip(COMPONENTS, delta):
            ours = values[f"joint{i}.{comp}"]
            if comp.startswith("d"):
                assert ours * 1e3 == pytest.approx(value, abs=3e-4), f"joint{i}.{comp}"
            else:
                assert ours == pytest.approx(value, abs=1e-6), f"joint{i}.{comp}"
        if offsets:
            assert values[f"joint{i}.dq"] == pytest.approx(dq[i - 1], abs=1e-6)
    if offsets:
        # coupled pairs split equally (minimum norm of the summed first-order steps), as in the
        # paper
        assert values["joint1.rx"] == pytest.approx(values["joint1.dq"], abs=1e-7)
        assert (
            values["joint2.rz"]
            == pytest.approx(values["joint2.dq"], abs=1e-7)
            == pytest.approx(0.001, abs=1e-6)
        )


def span(vectors):
    Q, _ = np.linalg.qr(np.array(vectors, dtype=float).T)
    return Q @ Q.T


def paper_null_space(rows, names):
    """The paper case's null vectors ('+1*thx1 +312.5*dx2 ...', mm and rad; see docs/math.md,
    'Identifiability') as SI vectors in our parameter names."""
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
def test_example1_unidentifiable_combinations_are_the_expected_null_vectors(
    paper_cases, offsets, key
):
    case = paper_cases["example1"]
    *_, result = calibrate(case, offsets)
    names = list(result.fit.layout.names)
    ours = [[dict(c.coefficients).get(n, 0.0) for n in names] for c in result.fit.unidentifiable]
    theirs = paper_null_space(case["identifiability"][key]["null_space_rref"], names)
    assert np.allclose(span(ours), span(theirs), atol=1e-6)
    if not offsets:
        assert [c.text for c in result.fit.unidentifiable] == [
            "joint1.dx + joint2.dy",
            "joint1.rx + 0.3125*joint2.dx + joint2.ry",
        ]


def test_example2_identification(paper_cases):
    case = paper_cases["example2"]
    model, joint_values, truth, result = calibrate(case, offsets=False)
    assert (
        result.convergence.converged
        and result.convergence.iterations in (3, 4)
        and result.convergence.step_norms[-1] < 1e-5
    )
    assert (result.fit.n_parameters, result.statistics.n_identifiable) == (
        24,
        18,
    )  # virtual dyads 2 and 4 fixed
    rot, pos = max_block_differences(
        result.fit.calibrated.frame_placements(joint_values(case["q_table"]))[0],
        case["paper"]["calibrated_6param"],
    )
    # the paper's pose set is unknown: its calibrated pose is matched to 5.1e-5 rad and 0.032 mm
    # (measured), asserted with margin at 6e-5 rad and 0.05 mm
    assert rot <= 6e-5 and pos.max() <= 0.05
    values = result.fit.parameters.as_dict()
    assert values["joint5.rz"] == pytest.approx(
        values["joint6.rz"], abs=1e-6
    )  # equal split, paper: 0.002034 both
    assert values["joint5.rz"] == pytest.approx(0.002034, abs=2e-6)


# Table III's 24 identified parameters against ours. The paper did not print its 20 calibration
# poses, so tests/data/paper_cases.json stores one set of 20 random poses (q1, q3, q5 ~ U(-pi, pi),
# q6 ~ U(0, 200) mm). The comparison is limited by that set, not by print precision. In the paper's
# metric (mm and rad alike), Example 2 has three identifiable singular values at only 1.5e-6 to
# 3.1e-6 of the largest. Along those directions, the minimum-norm solution depends on the poses by
# a few hundredths of a millimetre.
# Measured with the stored set: largest difference 0.0163 mm (X5 dx: 2.7876 against 2.7713;
# X3 dy 1.1498 against 1.1342) and 8.35e-5 rad (X3 rz: 0.009645 against 0.009729).
# Over 12 other random sets of 20 poses the largest differences were 0.016-0.022 mm and
# 7.2e-5-8.4e-5 rad.
# Tolerances, 0.02 mm and 1e-4 rad, hold for the stored set with about 20 % margin. They catch a
# wrong convention: with rigid error injection the same comparison gives 0.029 mm / 1.2e-4 rad,
# with rigid updates 9.6e-4 rad, and with metres instead of mm in the minimum-norm metric
# (length_unit_m=1) 1.9 mm.
TABLE3_TOL_MM, TABLE3_TOL_RAD = 0.02, 1e-4


def test_example2_all_identified_parameters_match_table3(paper_cases):
    case = paper_cases["example2"]
    *_, result = calibrate(case, offsets=False)
    values = result.fit.parameters.as_dict()
    printed = case["paper"]["identified_6param"]
    identified = {
        k: v for k, v in printed.items() if any(v)
    }  # X2 and X4 (virtual dyads) are fixed at 0
    assert sorted(identified) == ["X1", "X3", "X5", "X6"]
    assert sorted(f"joint{k[1:]}.{c}" for k in identified for c in COMPONENTS) == sorted(
        result.fit.layout.names
    )
    misses = []
    for key, delta in identified.items():
        for comp, paper in zip(COMPONENTS, delta):
            name = f"joint{key[1:]}.{comp}"
            ours, tol = (
                (values[name] * 1e3, TABLE3_TOL_MM)
                if comp.startswith("d")
                else (values[name], TABLE3_TOL_RAD)
            )
            if not abs(ours - paper) <= tol:
                misses.append(f"{key} {comp}: ours {ours:.6f}, paper {paper:.6f}")
    assert not misses, misses


@pytest.mark.parametrize("key", ["example1", "example2"])
def test_two_orders_of_magnitude_more_accurate(paper_cases, key):
    case = paper_cases[key]
    model, joint_values, truth, result = calibrate(case, offsets=False)
    rng = np.random.default_rng(1)
    types = [t for t in case["joint_types"] if t in ("R", "P")]
    q = np.column_stack(
        [rng.uniform(0, 0.2, 200) if t == "P" else rng.uniform(-np.pi, np.pi, 200) for t in types]
    )
    errors = [
        np.linalg.norm(
            m.frame_placements(q)[:, :3, 3] - truth.frame_placements(q)[:, :3, 3], axis=1
        ).mean()
        for m in (model, result.fit.calibrated)
    ]
    assert errors[0] / errors[1] > 100
