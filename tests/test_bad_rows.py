"""Bad rows are flagged or refused: outliers, joint readings beyond the limits, too little
redundancy."""

import numpy as np
import pytest
from conftest import arm, dataset, perturbed

from modcal_pin.cli import main
from modcal_pin.engine.diagnostics import _normal_quantile, chi2_quantile
from modcal_pin.engine.error_model import error_layout
from modcal_pin.engine.identify import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.exceptions import ModcalError
from modcal_pin.measurements.measurement_files import write_csv
from modcal_pin.measurements.measurement_set import MeasurementSet

NOISE_M = 0.05e-3


def corrupted(data, rows, size_m, seed=0):
    rng = np.random.default_rng(seed)
    positions = np.array(data.positions)
    directions = rng.normal(size=(len(rows), 3))
    positions[rows] += size_m * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    return MeasurementSet(
        data.joint_names, data.joint_values, positions, data.rotations, data.frames
    )


@pytest.fixture(scope="module")
def ur10_case():
    model = arm("ur10")
    truth, _ = perturbed(model, seed=21)
    clean = dataset(truth, 100, 22, measure="position", noise_m=NOISE_M)
    held_out = dataset(truth, 100, 23, measure="position", noise_m=NOISE_M)
    return model, clean, held_out


@pytest.mark.parametrize("loss", ["huber", "soft_l1", "cauchy"])
def test_robust_fit_with_five_percent_bad_rows(ur10_case, loss):
    model, clean, held_out = ur10_case
    bad = [3, 17, 42, 64, 88]
    dirty = corrupted(clean, bad, 0.01)
    layout = error_layout(model, tool=False)
    reference = identify(Problem(model, clean, layout), IdentifyOptions(noise_m=NOISE_M))
    robust = identify(Problem(model, dirty, layout), IdentifyOptions(noise_m=NOISE_M, loss=loss))

    def score(r):
        return evaluate(
            r.fit.calibrated, held_out, registration=r.registration.fitted
        ).rms_position_m

    assert score(robust) < 1.2 * score(reference), (score(robust), score(reference))
    assert len(set(o.row for o in robust.statistics.outliers) & set(bad)) >= 4
    assert (
        not reference.statistics.outliers or len(reference.statistics.outliers) <= 1
    )  # clean data: nothing (or a stray row)


def test_plain_least_squares_flags_the_bad_rows(ur10_case):
    model, clean, _ = ur10_case
    bad = [5, 50, 95]
    result = identify(
        Problem(model, corrupted(clean, bad, 0.01), error_layout(model, tool=False)),
        IdentifyOptions(noise_m=NOISE_M),
    )
    assert {o.row for o in result.statistics.outliers} >= set(bad)
    worst = result.statistics.outliers[0]
    assert worst.position_m > 5e-3 and worst.score > 10


def test_chi_square_quantiles_match_scipy():
    from scipy.stats import chi2, norm

    for p in (1e-300, 1e-12, 0.01, 0.5, 0.99, 1 - 1e-12):  # the start of chi2_quantile's steps
        assert _normal_quantile(p) == pytest.approx(norm.ppf(p), rel=1e-13, abs=1e-15)

    for k in (1, 3, 6, 570, 60000):  # (the judged subspace asks for m - r degrees of freedom)
        for p in (1e-6, 0.01, 0.5, 0.99, 0.999):
            assert chi2_quantile(p, k) == pytest.approx(chi2.ppf(p, k), rel=1e-9)


def test_a_joint_reading_beyond_its_limit_is_refused_by_row_and_joint():
    model = arm("panda")
    data = dataset(model, 30, 1, noise_m=NOISE_M)
    values = np.array(data.joint_values)
    j4 = data.joint_names.index("panda_joint4")
    values[7, j4] = 1.0  # limits -3.07 .. -0.07
    bad = MeasurementSet(data.joint_names, values, data.positions, data.rotations)
    with pytest.raises(
        ModcalError,
        match=r"data row 7 \(0-based\): joint 'panda_joint4' reads 1 rad, beyond its "
        r"limits \[-3.07.*-0.0698",
    ):
        identify(Problem(model, bad, error_layout(model)))
    lo, _ = model.joint_limits()
    values[7, j4] = lo[3] - 1e-3  # a hair past: a warning only
    grazing = identify(
        Problem(
            model,
            MeasurementSet(data.joint_names, values, data.positions, data.rotations),
            error_layout(model),
            known_base=True,
            known_marker=True,
        )
    )
    assert any("panda_joint4" in w and "past its limits" in w for w in grazing.validation.warnings)


def test_no_redundancy_is_an_error_and_little_is_a_warning(tmp_path, capsys):
    model = arm("ur10")
    truth, _ = perturbed(model, seed=2)
    with pytest.raises(
        ModcalError,
        match=r"5 measurements give 30 equations \(6 per row\), no more than the 30 "
        r"parameters .* identify 30 parameters here, so measure at least 6 rows",
    ):
        identify(
            Problem(
                model,
                dataset(truth, 5, 3, noise_m=NOISE_M),
                error_layout(model),
                known_base=True,
                known_marker=True,
            )
        )
    few = identify(
        Problem(
            model,
            dataset(truth, 8, 3, noise_m=NOISE_M, noise_rad=1e-4),
            error_layout(model),
            known_base=True,
            known_marker=True,
        ),
        IdentifyOptions(noise_m=NOISE_M, noise_rad=1e-4),
    )
    assert any("low redundancy" in w for w in few.validation.warnings)
    write_csv(tmp_path / "five.csv", dataset(truth, 5, 3, noise_m=NOISE_M))
    code = main(
        [
            "calibrate",
            "ur10",
            str(tmp_path / "five.csv"),
            "--tool",
            "tool0",
            "--known-base",
            "--known-marker",
        ]
    )
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "30 equations" in err


def test_outliers_reach_the_report_and_stderr(ur10_case, tmp_path, capsys):
    import json

    model, clean, _ = ur10_case
    write_csv(tmp_path / "dirty.csv", corrupted(clean, [10, 60], 0.02))
    code = main(
        [
            "calibrate",
            "ur10",
            str(tmp_path / "dirty.csv"),
            "--tool",
            "tool0",
            "--report",
            str(tmp_path / "r.json"),
        ]
    )
    err = capsys.readouterr().err
    report = json.loads((tmp_path / "r.json").read_text())
    assert code == 0 and {o["row"] for o in report["outliers"]} >= {10, 60}
    assert "outliers" in err and "--loss huber" in err


def test_copies_of_one_pose_are_refused():
    model = arm("ur10")
    one = dataset(model, 1, 3, noise_m=NOISE_M)
    copies = MeasurementSet(
        one.joint_names,
        np.repeat(one.joint_values, 40, axis=0),
        np.repeat(one.positions, 40, axis=0),
        np.repeat(one.rotations, 40, axis=0),
    )
    with pytest.raises(
        ModcalError, match=r"only 1 distinct ones .* measure at least \d+ different configurations"
    ):
        identify(Problem(model, copies, error_layout(model)))


@pytest.mark.parametrize(
    "urdf,message",
    [
        (
            """<robot name="r"><link name="a"/><link name="b"/>
        <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>""",
            r"revolute joint 'j' has the axis '0 0 0'",
        ),
        (
            """<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
        <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="j2" type="fixed"><parent link="c"/><child link="b"/></joint></robot>""",
            r"link 'b' is the child of two joints, 'j1' and 'j2'",
        ),
        ("not a robot", r"is not valid XML"),
        ("<robots/>", r"root element <robots>; expected <robot>"),
    ],
)
def test_malformed_robots_are_refused(urdf, message, capfd):
    from modcal_pin.robot.loading import from_urdf_text

    with pytest.raises(ModcalError, match=message):
        from_urdf_text(urdf, ["b"])
    assert capfd.readouterr().err == ""  # no urdfdom lines before our error


def past_limits(data, rows, joint, value):
    """The data with ``joint`` reading ``value`` on ``rows``."""
    values = np.array(data.joint_values)
    values[rows, data.joint_names.index(joint)] = value
    return MeasurementSet(data.joint_names, values, data.positions, data.rotations, data.frames)


def test_rows_past_a_limit_can_be_dropped_instead_of_refusing_the_data(ur10_case):
    from modcal_pin.measurements.consistency import check_measurements, drop_out_of_limits

    model, clean, _ = ur10_case
    lo, hi = model.joint_limits()
    data = past_limits(
        past_limits(clean, [7, 30], "elbow_joint", hi[2] + 0.5), [12], "wrist_2_joint", lo[4] - 0.1
    )
    data = past_limits(
        data, [40], "wrist_3_joint", hi[5] + 0.001
    )  # within the tolerance: kept (a warning)
    with pytest.raises(ModcalError, match="data row 7 .*'elbow_joint'.*fix or drop the row"):
        check_measurements(model, data)
    kept, dropped = drop_out_of_limits(model, data)
    assert [(d.row, d.joint) for d in dropped] == [
        (7, "elbow_joint"),
        (12, "wrist_2_joint"),
        (30, "elbow_joint"),
    ]
    assert dropped[0].value == hi[2] + 0.5 and (dropped[0].lower, dropped[0].upper) == (
        lo[2],
        hi[2],
    )
    rest = [r for r in range(len(data)) if r not in (7, 12, 30)]
    assert np.array_equal(kept.joint_values, data.joint_values[rest])
    assert np.array_equal(kept.positions, data.positions[rest])
    assert check_measurements(model, kept)  # only the grazing row's warning is left
    assert drop_out_of_limits(model, clean) == (clean, ())
    with pytest.raises(
        ModcalError, match="every one of the 100 data rows reads a joint past its limits"
    ):
        drop_out_of_limits(model, past_limits(clean, slice(None), "elbow_joint", hi[2] + 1))


def test_drop_out_of_limits_on_the_command_line(ur10_case, tmp_path, capsys):
    import json

    model, clean, _ = ur10_case
    hi = model.joint_limits()[1]
    write_csv(tmp_path / "data.csv", past_limits(clean, [3, 9], "shoulder_pan_joint", hi[0] + 0.3))
    argv = [
        "calibrate",
        "ur10",
        str(tmp_path / "data.csv"),
        "--tool",
        "tool0",
        "--noise-mm",
        "0.05",
    ]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert (
        err.count("\n") == 1
        and "data row 3" in err
        and "--drop-out-of-limits leaves such rows out" in err
    )
    assert main([*argv, "--drop-out-of-limits", "--report", str(tmp_path / "r.json")]) == 0
    err = capsys.readouterr().err
    assert (
        "dropped 2 rows with a joint past its limits: data row 3 (shoulder_pan_joint" in err
        and "data row 9" in err
    )
    report = json.loads((tmp_path / "r.json").read_text())
    assert [d["row"] for d in report["dropped_rows"]] == [3, 9] and report["calibration"]["after"][
        "n"
    ] == 98
