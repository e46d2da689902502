"""``modcal frames ROBOT``: the robot's frames, grouped by chain under the joints that move them."""

from __future__ import annotations

import argparse
import textwrap

from ..exceptions import counted
from ..robot.chains import JOINT_KINDS
from ..robot.model import KinematicModel
from .inputs import load_robot

WIDTH = 110


def frame_lines(model: KinematicModel) -> list[str]:
    """The listing: one group per chain (:meth:`modcal_pin.robot.structure.Structure.chains`), one
    line per joint with the frames it carries; a frame moves with its joint and every joint above
    it."""
    tree = model.structure
    chains = tree.chains()
    movable = sum(1 for t in tree.joint_types[1:] if t in JOINT_KINDS)
    frames = sum(len(f) for chain in chains for f in chain.frames)
    lines = [
        f"{model.name}: {counted(frames, 'frame')}, {counted(len(tree.joint_names) - 1, 'joint')} "
        f"({movable} movable) in {counted(len(chains), 'chain')}. Each frame moves with the joint "
        "it is listed under and every joint above it; give any of them to --tool."
    ]
    for k, chain in enumerate(chains, start=1):
        start = "from the root" if chain.after == 0 else f"after {tree.joint_names[chain.after]}"
        lines.append(f"chain {k} ({start}):")
        for joint, carried in zip(chain.joints, chain.frames):
            kind = JOINT_KINDS.get(
                tree.joint_types[joint], tree.joint_types[joint].removeprefix("JointModel")
            )
            label = (
                "root (moves with no joint)"
                if joint == 0
                else f"{tree.joint_names[joint]} ({kind})"
            )
            names = ", ".join(tree.frame_names[f] for f in carried) or "no frames"
            lines.append(
                textwrap.fill(
                    f"{label}: {names}",
                    WIDTH,
                    initial_indent="  ",
                    subsequent_indent="      ",
                    break_on_hyphens=False,
                    break_long_words=False,
                )
            )  # names stay whole
    return lines


def run_frames(args: argparse.Namespace) -> int:
    print("\n".join(frame_lines(load_robot(args))))
    return 0
