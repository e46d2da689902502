"""``modcal frames ROBOT`` and the tree it prints: chains from the root, frames under the joint
that moves them; every listed frame can be measured."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from modcal_pin.cli import main
from modcal_pin.robot.loading import load_model

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def listing(capsys, *argv) -> list[str]:
    assert main(["frames", *map(str, argv)]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return out.splitlines()


def groups(lines: list[str]) -> dict[str, dict[str, list[str]]]:
    """chain header -> {joint label: frames}, from the printed listing (wrapped lines joined)."""
    out: dict[str, dict[str, list[str]]] = {}
    chain = None
    for line in lines[1:]:
        if line.startswith("chain "):
            chain = line
            out[chain] = {}
        elif line.startswith("      "):
            label = list(out[chain])[-1]
            out[chain][label] += [n.strip() for n in line.split(",") if n.strip()]
        else:
            label, names = line.strip().split(": ", 1)
            out[chain][label] = [n.strip() for n in names.split(",") if n.strip()]
    return out


def test_a_serial_arm_is_one_chain_with_frames_under_their_joints(capsys):
    lines = listing(capsys, "ur10")
    assert lines[0].startswith("ur10: 15 frames, 6 joints (6 movable) in 1 chain.")
    ((chain, joints),) = groups(lines).items()
    assert chain == "chain 1 (from the root):"
    assert list(joints) == ["root (moves with no joint)"] + [
        f"{j} (revolute)"
        for j in (
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        )
    ]
    assert (
        "tool0" in joints["wrist_3_joint (revolute)"]
        and "base_link" in joints["root (moves with no joint)"]
    )


def test_a_tree_is_cut_at_its_branches(capsys):
    chains = groups(listing(capsys, "tiago_no_hand"))
    after = {header: list(joints) for header, joints in chains.items()}
    arm = next(h for h, j in after.items() if "arm_1_joint (revolute)" in j)
    head = next(h for h, j in after.items() if "head_1_joint (revolute)" in j)
    assert arm != head and "after torso_lift_joint" in arm and "after torso_lift_joint" in head
    assert after[arm] == [f"arm_{k}_joint (revolute)" for k in range(1, 8)]
    assert "arm_tool_link" in chains[arm]["arm_7_joint (revolute)"]
    assert any("wheel_left_joint (continuous)" in j for j in after.values())


def test_every_listed_frame_is_moved_by_the_joints_above_it(capsys):
    """Measuring a listed frame gives a chain of exactly the joints printed above it."""
    chains = groups(listing(capsys, EXAMPLES / "paper_figure5.yaml"))
    parents = {}
    for header, joints in chains.items():
        before = re.match(r"chain \d+ \((?:from the root|after (.+))\):", header).group(1)
        path = list(parents.get(before, []))
        for label, frames in joints.items():
            if not label.startswith("root"):
                path.append(label.split(" ")[0])
            parents[label.split(" ")[0]] = list(path)
            for frame in frames:
                model = load_model_from_aim(frame)
                assert list(model.joints) == path, (frame, path)


def load_model_from_aim(frame: str):
    from modcal_pin.assembly.compiler import aim_to_urdf
    from modcal_pin.robot.loading import from_urdf_text

    compiled = aim_to_urdf(EXAMPLES / "paper_figure5.yaml")
    return from_urdf_text(compiled.urdf, [frame])


def test_the_unknown_frame_error_points_to_the_listing(capsys):
    assert main(["simulate", "ur10", "--tool", "tool_0", "--poses", "3", "-o", "never.csv"]) == 1
    err = capsys.readouterr().err
    assert "did you mean 'tool0'" in err and "`modcal frames ROBOT`" in err and err.count("\n") == 1
    with pytest.raises(KeyError, match="modcal frames ROBOT"):
        load_model("ur10", ["tool_0"])


def test_names_are_never_broken_at_hyphens(tmp_path, capsys):
    """A copied name must be the name: long hyphenated frame names stay whole on one line each."""
    names = [f"left-gripper-finger-{k}-tip-sensor-link" for k in range(8)]
    links = "".join(
        f'<link name="{n}"/><joint name="{n}-joint" type="fixed"><parent link="l1"/>'
        f'<child link="{n}"/></joint>'
        for n in names
    )
    (tmp_path / "r.urdf").write_text(
        '<robot name="r"><link name="base"/><link name="l1"/><joint name="j1" '
        'type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit '
        'effort="1" lower="-3" upper="3" velocity="1"/></joint>'
        f"{links}</robot>"
    )
    lines = listing(capsys, tmp_path / "r.urdf")
    assert len(lines) > 4  # the long list of j1's frames is wrapped
    listed = [n for joints in groups(lines).values() for frames in joints.values() for n in frames]
    assert set(names) <= set(listed) and all(
        n in ("base", "l1") or n.endswith(("-link", "-joint")) for n in listed
    )
