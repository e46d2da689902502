"""All or nothing: a command that fails leaves every input byte for byte as it was and no new file
(no output, no temporary), and outputs that are inputs or each other are refused however spelled."""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import pytest

from modcal_pin.cli import main
from modcal_pin.exceptions import ModcalError
from modcal_pin.files import write_all_atomic
from modcal_pin.robot.loading import example_robot_data_urdf

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A folder of good inputs: a UR10 URDF, tracker data and held-out data, a column map, a
    calibrate report, the SCARA's AIM."""
    folder = tmp_path_factory.mktemp("inputs")
    shutil.copy(example_robot_data_urdf("ur10")[0], folder / "robot.urdf")
    shutil.copy(ROOT / "examples" / "paper_scara.yaml", folder / "scara.yaml")
    assert (
        main(
            [
                "simulate",
                str(folder / "robot.urdf"),
                "--tool",
                "tool0",
                "--poses",
                "40",
                "--seed",
                "2",
                "-o",
                str(folder / "data.csv"),
                "--validation-poses",
                "20",
                "--validation-out",
                str(folder / "valid.csv"),
            ]
        )
        == 0
    )
    (folder / "map.yaml").write_text("columns: {x: x, y: y, z: z}\nlength_unit: m\n")
    assert (
        main(
            [
                "calibrate",
                str(folder / "robot.urdf"),
                str(folder / "data.csv"),
                "--tool",
                "tool0",
                "--report",
                str(folder / "report.json"),
            ]
        )
        == 0
    )
    return folder


def snapshot(folder: Path) -> dict[str, str]:
    """Every entry of the folder (hidden ones included): a file's sha256, where a link points, or
    "folder"."""

    def state(p: Path) -> str:
        if p.is_symlink():
            return f"-> {os.readlink(p)}"
        return "folder" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()

    return {p.name: state(p) for p in sorted(folder.iterdir())}


def corrupt(path: Path, old: str | None, new: str) -> None:
    text = path.read_text()
    if old is None:
        path.write_text(text[: len(text) // 2] + new)
    else:
        assert old in text, old
        path.write_text(text.replace(old, new, 1))


CALIBRATE_ALL = [
    "calibrate",
    "robot.urdf",
    "data.csv",
    "--tool",
    "tool0",
    "--validate",
    "valid.csv",
    "-o",
    "out.urdf",
    "--report",
    "out.json",
    "--overlay",
    "out.yaml",
]
CASES = {  # input corrupted: (file, text replaced (None: cut in half), new text, command)
    "URDF": ("robot.urdf", None, "", CALIBRATE_ALL),
    "AIM": (
        "scara.yaml",
        '"(z,-y)"',
        '"(z,z)"',
        [
            "simulate",
            "scara.yaml",
            "--tool",
            "v6_ee",
            "--poses",
            "20",
            "-o",
            "out.csv",
            "--truth-out",
            "out.urdf",
            "--validation-poses",
            "5",
            "--validation-out",
            "out_valid.csv",
        ],
    ),
    "CSV": ("data.csv", "\n", "\nnot,a,row\n", CALIBRATE_ALL),
    "column map": (
        "map.yaml",
        "length_unit: m",
        "length_unit: inch",
        CALIBRATE_ALL + ["--columns", "map.yaml"],
    ),
    "registration report": (
        "report.json",
        None,
        "",
        [
            "view",
            "robot.urdf",
            "--tool",
            "tool0",
            "--data",
            "data.csv",
            "--registration",
            "report.json",
            "--html",
            "out.html",
        ],
    ),
    "validation CSV": ("valid.csv", "\n", "\n1,2\n", CALIBRATE_ALL),
    "too few poses (fails in the fit)": ("data.csv", None, "", CALIBRATE_ALL),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_failing_run_changes_nothing(case, inputs, tmp_path, monkeypatch, capsys):
    for p in inputs.iterdir():
        shutil.copy(p, tmp_path / p.name)
    name, old, new, argv = CASES[case]
    if case.startswith("too few"):
        lines = (tmp_path / name).read_text().splitlines()
        (tmp_path / name).write_text("\n".join(lines[:4]) + "\n")
    else:
        corrupt(tmp_path / name, old, new)
    before = snapshot(tmp_path)
    monkeypatch.chdir(tmp_path)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1, err
    assert snapshot(tmp_path) == before  # same files, same bytes: no output, no temporary file


def test_the_same_commands_succeed_on_the_good_inputs(inputs, tmp_path, monkeypatch, capsys):
    """The cases above fail for their corruption, not for their command line."""
    for p in inputs.iterdir():
        shutil.copy(p, tmp_path / p.name)
    monkeypatch.chdir(tmp_path)
    for case in ("URDF", "AIM", "column map"):
        assert main(CASES[case][3]) == 0, (case, capsys.readouterr().err)
    assert {"out.urdf", "out.json", "out.yaml", "out.csv", "out_valid.csv"} <= set(
        os.listdir(tmp_path)
    )
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def spellings(folder: Path, name: str) -> dict[str, str]:
    """One file named many ways, from inside ``folder``: relative, dotted, absolute, through a
    symbolic link to it, through a symbolic link to its folder, and a hard link."""
    (folder / "sub").mkdir(exist_ok=True)
    (folder / "link.csv").symlink_to(folder / name)
    (folder / "dirlink").symlink_to(folder)
    os.link(folder / name, folder / "hard.csv")
    return {
        "relative": name,
        "dotted": f"./sub/../{name}",
        "absolute": str(folder / name),
        "symbolic link": "link.csv",
        "folder link": f"dirlink/{name}",
        "hard link": "hard.csv",
    }


def test_an_input_is_refused_as_an_output_however_spelled(inputs, tmp_path, monkeypatch, capsys):
    for p in inputs.iterdir():
        shutil.copy(p, tmp_path / p.name)
    monkeypatch.chdir(tmp_path)
    ways = spellings(tmp_path, "data.csv")
    before = snapshot(tmp_path)
    for how, spelled in ways.items():
        for flag in ("-o", "--report", "--overlay"):
            code = main(["calibrate", "robot.urdf", "data.csv", "--tool", "tool0", flag, spelled])
            err = capsys.readouterr().err
            assert code == 1 and "also an input" in err and err.count("\n") == 1, (how, flag, err)
    code = main(
        [
            "simulate",
            "robot.urdf",
            "--tool",
            "tool0",
            "--poses",
            "5",
            "-o",
            "out.csv",
            "--truth-out",
            "dirlink/robot.urdf",
        ]
    )
    assert code == 1 and "also an input" in capsys.readouterr().err
    assert snapshot(tmp_path) == before


def test_two_outputs_that_are_one_file_are_refused_however_spelled(
    inputs, tmp_path, monkeypatch, capsys
):
    for p in inputs.iterdir():
        shutil.copy(p, tmp_path / p.name)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "old.json").write_text("{}")
    ways = spellings(tmp_path, "old.json")
    before = snapshot(tmp_path)
    for how, spelled in ways.items():
        if how == "relative":
            continue
        code = main(
            [
                "calibrate",
                "robot.urdf",
                "data.csv",
                "--tool",
                "tool0",
                "-o",
                "old.json",
                "--report",
                spelled,
            ]
        )
        err = capsys.readouterr().err
        assert code == 1 and "are the same file" in err and err.count("\n") == 1, (how, err)
    assert snapshot(tmp_path) == before


def test_several_outputs_are_written_all_or_none(tmp_path):
    first, second = tmp_path / "a.txt", tmp_path / "b.txt"
    first.write_text("old")
    with pytest.raises(ModcalError, match="folder .* does not exist"):
        write_all_atomic([(first, "new"), (tmp_path / "missing" / "b.txt", "new")])
    with pytest.raises(TypeError):
        write_all_atomic([(first, "new"), (second, 42)])
    assert first.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["a.txt"]
    write_all_atomic([(first, "new"), (second, b"two")])
    assert first.read_text() == "new" and second.read_bytes() == b"two"
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt"]


def test_simulate_that_fails_after_measuring_writes_nothing(tmp_path, monkeypatch, capsys):
    """The nominal-error figure simulate prints is computed before anything is written: a
    configuration it refuses (a continuous joint at 100 rad reads as degrees) leaves no data
    file."""
    (tmp_path / "r.urdf").write_text(
        '<robot name="r"><link name="base"/><link name="l1"/><link name="tool"/>'
        '<joint name="j1" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 '
        '1"/></joint><joint name="t" type="fixed"><parent link="l1"/><child link="tool"/><origin '
        'xyz="0.3 0 0"/></joint></robot>'
    )
    (tmp_path / "q.csv").write_text("j1\n0.5\n100.0\n")
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    code = main(
        [
            "simulate",
            "r.urdf",
            "--tool",
            "tool",
            "--configurations",
            "q.csv",
            "-o",
            "data.csv",
            "--truth-out",
            "truth.urdf",
        ]
    )
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "j1" in err, err
    assert snapshot(tmp_path) == before
