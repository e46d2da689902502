"""Planning touches (issue 18): select-poses --contacts and score-poses on a contact file, the
count of directions a set identifies, and the touches really touching their targets."""

import json

import numpy as np
import pytest

from modcal_pin import error_layout
from modcal_pin.cli import main
from modcal_pin.engine.contact_parameterisation import KnownTargets
from modcal_pin.measurements.contact_files import read_touches
from modcal_pin.planning.contact_design import covariance, identified_directions
from modcal_pin.planning.contact_plans import (
    ContactPlanOptions,
    ContactTargets,
    plan_contacts,
    score_contacts,
)
from modcal_pin.planning.contact_simulation import Plane
from modcal_pin.robot.loading import from_urdf_file, load_model

MARKER = (0.01, 0.0, 0.1)
PLANE = "table=0,0,1,0.3"  # z = 0.3 m: below the UR10's reach from above


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def ur10():
    return load_model("ur10", ["tool0"])


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    folder = tmp_path_factory.mktemp("touches")
    argv = ["select-poses", "ur10", "--tool", "tool0", "--contacts", "flush", "--targets", "2"]
    argv += ["--choose", "8", "--candidates", "60", "--marker", ",".join(map(str, MARKER))]
    argv += ["--noise-mm", "0.02", "--no-self-collision", "--seed", "3"]
    argv += ["-o", folder / "touches.csv", "--report", folder / "plan.json"]
    assert main([str(a) for a in argv]) == 0
    return folder


def test_counting_follows_the_max_std_rule_registration_first():
    # one registration parameter, two robot parameters; the second robot column repeats the
    # registration's (the registration takes it), the first is seen with std 1/2000
    M = np.array([[4e6, 0.0, 4e6], [0.0, 4e6, 0.0], [4e6, 0.0, 4e6]])
    registration = np.array([True, False, False])
    found = identified_directions(M, registration, max_std=1e-3)
    assert (found.registration, found.robot, found.left_out) == (1, 1, 0)
    assert identified_directions(M, registration, max_std=1e-4).count == 0  # std 5e-4 > 1e-4
    weak = np.diag([4e6, 4e6, 1e4])  # std 1e-2: seen, but no better than max_std
    found = identified_directions(weak, registration, max_std=1e-3)
    assert (found.count, found.left_out) == (2, 1)
    cov = covariance(weak, found.basis)
    np.testing.assert_allclose(np.diag(cov), [0.25e-6, 0.25e-6, 0.0], atol=1e-18)


def test_the_written_plan_is_a_contact_file_calibrate_reads(planned, capsys):
    tracker, contacts = read_touches(planned / "touches.csv")
    assert tracker is None and len(contacts) == 8
    assert set(contacts.kinds) == {"flush"} and set(contacts.axes) == {"-z"}
    assert set(contacts.targets) <= {"P1", "P2"}
    report = json.loads((planned / "plan.json").read_text())
    assert report["predicted"]["identified_directions"] >= 1
    assert set(report["targets"]["planes"]) == {"P1", "P2"}
    code, out, err = run(capsys, "calibrate", "ur10", planned / "touches.csv", "--tool", "tool0")
    assert code == 0, err
    assert "directions identifiable" in out


def test_chosen_touches_touch_their_known_plane_on_the_nominal_robot(ur10):
    plane = Plane(np.array([0.0, 0.0, 1.0]), 0.3)
    targets = ContactTargets("flush", planes={"table": plane}, known=True)
    options = ContactPlanOptions(n_candidates=40, marker=MARKER, self_collision=None)
    plan = plan_contacts(ur10, error_layout(ur10), targets, 6, np.random.default_rng(0), options)
    poses = ur10.frame_placements(plan.touches.joint_values)
    tips = poses[:, :3, :3] @ np.array(MARKER) + poses[:, :3, 3]
    assert np.max(np.abs(plane.signed_distance(tips))) < 1e-6
    np.testing.assert_allclose(-poses[:, :3, 2], np.tile(plane.normal, (6, 1)), atol=1e-6)
    assert plan.predicted.identified.count >= plan.random_median.identified.count


def test_score_poses_gives_the_figures_of_a_direct_computation(planned, ur10, capsys):
    code, out, err = run(
        capsys,
        *("score-poses", "ur10", planned / "touches.csv", "--tool", "tool0", "--noise-mm", "0.02"),
        *("--marker", ",".join(map(str, MARKER)), "--no-self-collision"),
        *("--report", planned / "score.json"),
    )
    assert code == 0, err
    report = json.loads((planned / "score.json").read_text())
    _, contacts = read_touches(planned / "touches.csv")
    options = ContactPlanOptions(noise=(2e-5, 1e-4), marker=MARKER, self_collision=None)
    direct = score_contacts(ur10, error_layout(ur10), contacts, KnownTargets({}, {}), options)
    expected = direct.predicted.as_dict()
    assert report["predicted"]["identified_directions"] == expected["identified_directions"]
    assert report["predicted"]["fk_rms_m"] == pytest.approx(expected["fk_rms_m"], rel=1e-9)
    flush = report["predicted"]["heldout"]["flush"]
    assert flush["rms_m"] == pytest.approx(expected["heldout"]["flush"]["rms_m"], rel=1e-9)
    assert f"{expected['identified_directions']} directions identified" in out
    assert report["unidentified"] == [c.text for c in direct.unidentified]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--contacts", "distance", "--choose", "4"], "--distance-mm"),
        (["--contacts", "flush", "--choose", "50", "--candidates", "10"], "choose 50"),
        (["--contacts", "point", "--plane", PLANE, "--choose", "6"], "--plane"),
        (["--contacts", "flush", "--criterion", "O1", "--choose", "4"], "I or D"),
        (["--contacts", "flush", "--known-base", "--choose", "4"], "--known-base"),
        (["--marker", "0,0,0.1", "--choose", "4"], "--contacts"),
    ],
)
def test_bad_requests_are_one_line_errors(tmp_path, capsys, extra, message):
    argv = ["select-poses", "ur10", "--tool", "tool0", "--no-self-collision", *extra]
    code, _, err = run(capsys, *argv, "-o", tmp_path / "t.csv")
    assert code == 1 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "t.csv").exists()


def test_an_unknown_kind_in_a_contact_file_is_refused(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    joints = load_model("ur10", ["tool0"]).joints
    path.write_text(f"kind,target,{','.join(joints)}\nwall,P1,{','.join(['0.1'] * 6)}\n")
    code, _, err = run(capsys, "score-poses", "ur10", path, "--tool", "tool0")
    assert code == 1 and "wall" in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize(
    "extra, kind",
    [
        (
            ["--contacts", "point", "--point", "S1=0.6,0.2,0.4", "--point", "S2=0.5,-0.3,0.5"],
            "point",
        ),
        (["--contacts", "distance", "--distance-mm", "300"], "distance"),
    ],
)
def test_sockets_and_ballbar_plans_are_contact_files(tmp_path, capsys, extra, kind):
    path = tmp_path / "touches.csv"
    argv = ["select-poses", "ur10", "--tool", "tool0", "--no-self-collision", *extra]
    code, out, err = run(capsys, *argv, "--choose", "6", "--candidates", "24", "-o", path)
    assert code == 0, err
    _, contacts = read_touches(path)
    assert set(contacts.kinds) == {kind}
    counts = {t: contacts.targets.count(t) for t in set(contacts.targets)}
    if kind == "point":  # every socket touched 3 times at least, 6 touches in all
        assert len(contacts) == 6 and min(counts.values()) >= 3
    else:  # 6 pairs, each its own target, written with the bar's nominal length
        assert len(contacts) == 12 and set(counts.values()) == {2}
        np.testing.assert_array_equal(contacts.distance_m, 0.3)


def test_a_plan_is_rehearsed_by_a_true_robot_touching_its_targets(planned, capsys):
    made, truth_urdf = planned / "made.csv", planned / "truth.urdf"
    code, out, err = run(
        capsys,
        *("simulate", "ur10", "--tool", "tool0", "--contacts", "flush"),
        *("--configurations", planned / "touches.csv", "--plan", planned / "plan.json"),
        *("--noise-mm", "0", "--noise-mrad", "0", "--seed", "5", "--truth-out", truth_urdf),
        *("-o", made),
    )
    assert code == 0, err
    _, planned_touches = read_touches(planned / "touches.csv")
    _, touches = read_touches(made)
    assert touches.targets == planned_touches.targets
    truth = from_urdf_file(truth_urdf, "tool0")
    report = json.loads((planned / "plan.json").read_text())
    poses = truth.frame_placements(touches.joint_values)
    tips = poses[:, :3, :3] @ np.array(MARKER) + poses[:, :3, 3]
    for row, name in enumerate(touches.targets):
        plane = report["targets"]["planes"][name]
        assert abs(tips[row] @ plane["normal"] - plane["offset_m"]) < 1e-9
        np.testing.assert_allclose(-poses[row, :3, 2], plane["normal"], atol=1e-9)
    moved = np.abs(touches.joint_values - planned_touches.joint_values).max()
    assert 0 < moved < 0.05  # the true robot is off by millimetres: it touches nearby


def test_a_rehearsal_needs_its_plan(planned, tmp_path, capsys):
    argv = ["simulate", "ur10", "--tool", "tool0", "--contacts", "flush"]
    argv += ["--configurations", planned / "touches.csv", "-o", tmp_path / "m.csv"]
    code, _, err = run(capsys, *argv)
    assert code == 1 and "--plan" in err and len(err.strip().splitlines()) == 1
