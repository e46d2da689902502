"""Tracker rows and contacts in one problem: the stacked Jacobian against finite differences, the
robot fitted with both, each kind's noise estimated on its own."""

import csv
import json

import numpy as np

from modcal_pin import IdentifyOptions, MeasurementSet, Problem, error_layout, load_model
from modcal_pin.cli import main
from modcal_pin.engine.contact_fit import ContactProblem, _parameterisation, identify_contacts
from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.engine.parameterisation import State, composed
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.contact_campaign import Campaign, contact_campaign
from modcal_pin.planning.simulate import random_errors, simulate_measurements


def campaign(seed, poses=15, touches=20):
    rng = np.random.default_rng(seed)
    model = load_model("ur10", ["tool0"])
    layout = error_layout(model)
    truth = apply_errors(model, random_errors(layout, rng, 1e-3, 1e-3, 0.0))
    contacts, _ = contact_campaign(
        truth, Campaign("flush", 2, touches, 2e-5, 1e-4, (0.01, 0, 0.08)), rng
    )
    device = np.eye(4)
    device[:3, 3] = [0.5, -0.2, 0.1]
    tracker = simulate_measurements(
        truth, random_configurations(model, poses, rng), rng, "pose", 5e-5, 1e-4
    ).transformed(device)
    return model, layout, contacts, tracker, rng


def test_the_stacked_jacobian_matches_finite_differences():
    model, layout, contacts, tracker, rng = campaign(2)
    param = _parameterisation(
        ContactProblem(model, contacts, layout, tracker=Problem(model, tracker, layout)),
        IdentifyOptions(),
    )
    L = param.layout
    T, off = param.nominal_transforms.copy(), np.zeros(len(L.blocks))
    T = param.registered(T, param.evaluate(param.build(T, off, True), T, off))
    T, off = composed(T, off, rng.normal(0, 1e-3, L.size), L, False)
    # the tracker rows measured exactly where this point predicts (a pose residual's Jacobian is
    # the prediction's only at zero residual)
    at = param.evaluate(param.build(T, off, True), T, off).predicted[: param.split]
    exact = MeasurementSet(tracker.joint_names, tracker.joint_values, at[:, :3, 3], at[:, :3, :3])
    param = _parameterisation(
        ContactProblem(model, contacts, layout, tracker=Problem(model, exact, layout)),
        IdentifyOptions(),
    )

    def residuals(T, off):
        built = param.build(T, off, True)
        return built, param.evaluate(built, T, off)

    built, lin = residuals(T, off)
    rows = slice(param.split - 5, param.split + 15)  # across the two parts
    analytic = param.jacobian(State(T, off, built, lin), rows, np.zeros((L.size, 6, 20)))
    numeric = np.zeros_like(analytic)
    for i in range(L.size):
        step = np.zeros(L.size)
        step[i] = 1e-6
        plus = residuals(*composed(T, off, step, L, False))[1].residuals[rows]
        minus = residuals(*composed(T, off, -step, L, False))[1].residuals[rows]
        numeric[:, :, i] = -(plus - minus) / 2e-6
    assert np.abs(analytic - numeric).max() < 1e-7


def test_tracker_rows_and_flush_contacts_calibrate_together():
    model, layout, contacts, tracker, _ = campaign(3, poses=60, touches=30)
    result = identify_contacts(
        ContactProblem(model, contacts, layout, tracker=Problem(model, tracker, layout))
    )
    assert result.tracker["after"].rms_position_m < 1.2 * np.sqrt(3) * 5e-5
    assert result.residuals["flush"]["after"]["rms_m"] < 1.2 * 2e-5
    noise = result.noise["estimated"]
    assert (
        abs(noise["position"] / 5e-5 - 1) < 0.25 and abs(noise["position:flush"] / 2e-5 - 1) < 0.25
    )
    assert abs(noise["orientation:flush"] / 1e-4 - 1) < 0.3
    device = result.tracker["registration"].base
    assert np.abs(device[:3, 3] - [0.5, -0.2, 0.1]).max() < 5e-3


def merged(tracker_csv, contacts_csv, out):
    """One file: the tracker rows (no kind) and the contact rows, under one header."""
    tables = [
        list(csv.DictReader(open(path, encoding="utf-8"))) for path in (tracker_csv, contacts_csv)
    ]
    header = list(dict.fromkeys([*tables[0][0], *tables[1][0]]))
    with open(out, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, header)
        writer.writeheader()
        for table in tables:
            writer.writerows(table)


def test_one_file_of_tracker_rows_and_contacts_calibrates_on_the_command_line(tmp_path, capsys):
    """Both simulated from the same truth (same seed); the tracker in its own device frame."""
    common = ["--tool", "tool0", "--seed", "5", "--noise-mm", "0.02", "--noise-mrad", "0.1"]
    tracker, touches, both = tmp_path / "t.csv", tmp_path / "c.csv", tmp_path / "both.csv"
    assert main(["simulate", "ur10", *common, "--poses", "40", "-o", str(tracker),
                 "--device-frame", "0.5,-0.2,0.1,0,0,0.3"]) == 0  # fmt: skip
    assert main(["simulate", "ur10", *common, "--contacts", "flush", "--targets", "2",
                 "--poses", "25", "--marker", "0.01,0,0.08", "-o", str(touches)]) == 0  # fmt: skip
    merged(tracker, touches, both)
    report = tmp_path / "r.json"
    assert main(["calibrate", "ur10", str(both), "--tool", "tool0", "--report", str(report)]) == 0
    printed = capsys.readouterr().out
    assert "tracker rows: RMS position error" in printed and "flush contacts" in printed
    found = json.loads(report.read_text())
    assert found["calibration"]["tracker"]["after"]["rms_position_m"] < 1.3 * np.sqrt(3) * 2e-5
    assert found["calibration"]["contacts"]["flush"]["after"]["rms_m"] < 1.3 * 2e-5
    assert set(found["registration"]) >= {"planes", "tracker", "markers"}
