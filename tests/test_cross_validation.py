"""Cross-validation: K folds x R repeats, every held-out fold outside its own fit, failures reported."""

import json

import numpy as np
import pytest
from conftest import arm, perturbed

from modcal_pin import IdentifyOptions, Problem, evaluate, identify
from modcal_pin.cli import main
from modcal_pin.engine.error_model import error_layout
from modcal_pin.exceptions import InvalidValueError, ModcalError
from modcal_pin.measurements.measurement_files import write_csv
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.output import cross_validation as cv


@pytest.fixture(scope="module")
def tracker():
    """UR10 positions of two markers in 30 configurations, seen from an unknown device frame."""
    model = arm("ur10")
    truth, _ = perturbed(model, seed=3)
    rng = np.random.default_rng(1)
    q = random_configurations(model, 30, rng)
    offsets = [np.array([0.04, 0.0, 0.03]), np.array([-0.02, 0.05, 0.0])]
    poses = truth.frame_placements(q)
    points = [
        T[:3, :3] @ m + T[:3, 3] + [1.0, 0.3, -0.2] + rng.normal(0, 1e-4, 3)
        for T in poses
        for m in offsets
    ]
    data = MeasurementSet(
        model.joints,
        np.repeat(q, 2, axis=0),
        np.array(points),
        None,
        (),
        tuple(str(k + 1) for _ in q for k in range(2)),
    )
    return model, data


def test_each_fold_is_the_fit_of_the_other_folds_scored_through_its_registration(tracker):
    model, data = tracker
    layout = error_layout(model, tool=False)
    found = cv.cross_validate(Problem(model, data, layout), folds=3, repeats=2, seed=7)
    assert len(found.fits) == 6 and found.n_configurations == 30
    index, n = cv.configurations_of(data)
    order = np.random.default_rng(7).permutation(n)
    held = np.array_split(order, 3)[1]
    rows = np.isin(index, held)  # both markers of a configuration are held out together
    assert rows.sum() == 2 * len(held)
    result = identify(Problem(model, data.subset(np.flatnonzero(~rows)), layout))
    expected = evaluate(
        result.fit.calibrated,
        data.subset(np.flatnonzero(rows)),
        registration=result.registration.fitted,
    )
    assert found.fits[1].held_out.rms_position_m == pytest.approx(expected.rms_position_m, rel=1e-9)
    summary = found.summary()
    figures = [f.held_out.rms_position_m for f in found.fits]
    assert summary["held_out_rms_position_m"]["mean"] == pytest.approx(np.mean(figures))
    assert summary["held_out_rms_position_m"]["max"] == max(figures) and summary["n_failed"] == 0
    assert (
        1e-4 < summary["held_out_rms_position_m"]["mean"] < 5e-4
    )  # near the noise floor (0.17 mm)


def test_a_failing_fold_is_reported_not_hidden(tracker, monkeypatch):
    model, data = tracker
    real, calls = cv.identify, []

    def sometimes(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:  # the whole-data fit is the first call; the second fold fails
            raise ModcalError("joint elbow_joint past its limit in row 4")
        return real(*args, **kwargs)

    monkeypatch.setattr(cv, "identify", sometimes)
    found = cv.cross_validate(Problem(model, data, error_layout(model, tool=False)), folds=3)
    assert [f.error for f in found.fits] == [
        None,
        "joint elbow_joint past its limit in row 4",
        None,
    ]
    assert found.summary()["n_failed"] == 1 and found.summary()["n_fits"] == 3


@pytest.mark.parametrize(
    "folds, repeats, message",
    [
        (1, 1, "folds = 1; it must be an integer >= 2"),
        (31, 1, "only 30 configurations, fewer than the folds"),
        (2, 0, "repeats = 0"),
    ],
)
def test_folds_the_data_cannot_support_are_refused(tracker, folds, repeats, message):
    model, data = tracker
    with pytest.raises(InvalidValueError, match=message):
        cv.cross_validate(
            Problem(model, data, error_layout(model, tool=False)), folds=folds, repeats=repeats
        )


def test_folds_that_leave_a_fit_too_few_rows_are_refused():
    with pytest.raises(
        InvalidValueError, match="folds = 2 leaves fits of 6 configurations, fewer than the 9"
    ):
        cv.check_folds(12, 2, 1, 9)


def test_the_command_prints_the_spread_and_writes_the_report(tmp_path, capsys, tracker):
    model, data = tracker
    write_csv(tmp_path / "d.csv", data)
    code = main(
        [
            "cross-validate",
            "ur10",
            str(tmp_path / "d.csv"),
            "--tool",
            "tool0",
            "--measure",
            "position",
            "--folds",
            "3",
            "--repeats",
            "2",
            "--report",
            str(tmp_path / "cv.json"),
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads((tmp_path / "cv.json").read_text())
    mean = report["summary"]["held_out_rms_position_m"]["mean"]
    assert (
        f"mean {mean * 1e3:.4g} mm" in out
        and "6 fits on 30 configurations (0 failed, 0 misfit)" in out
    )
    assert len(report["fits"]) == 6 and report["fits"][0]["n_held_out"] == 10
    code = main(
        ["cross-validate", "ur10", str(tmp_path / "d.csv"), "--tool", "tool0", "--folds", "40"]
    )
    _, err = capsys.readouterr()
    assert (
        code == 1
        and "folds = 40: the data have only 30 configurations" in err
        and err.count("\n") == 1
    )
    code = main(
        ["cross-validate", "ur10", str(tmp_path / "d.csv"), "--tool", "tool0", "--folds", "1"]
    )
    _, err = capsys.readouterr()
    assert code == 1 and "--folds 1: it must be a finite number >= 2" in err


def test_options_reach_every_fit(tracker):
    model, data = tracker
    tight = cv.cross_validate(
        Problem(model, data, error_layout(model, tool=False)),
        IdentifyOptions(noise_m=1e-4, prior=False, max_std=1e-9),
        folds=3,
    )
    # a max_std no direction can meet leaves every robot direction at nominal in every fit
    assert all(f.largest_change_m == pytest.approx(0.0, abs=1e-12) for f in tight.fits)
