"""The robot and its error layout as the command line names them (shared by the commands)."""

from __future__ import annotations

import sys

from ..assembly.compiler import aim_to_urdf
from ..error_model import error_layout, tool_carrier
from ..loading import from_urdf_text, load_model

AIM_SUFFIXES = (".yaml", ".yml", ".json")   # a ROBOT argument with these is an AIM assembly file


def load_robot(args):
    """The robot named on the command line: URDF file, AIM assembly file or example-robot-data name."""
    frames = ",".join(args.tool) if args.tool else None
    if str(args.robot).lower().endswith(AIM_SUFFIXES):
        compiled = aim_to_urdf(args.robot, args.catalog)
        return from_urdf_text(compiled.urdf, frames, args.package_dir, source=str(args.robot))
    return load_model(args.robot, frames, args.package_dir)


def robot_layout(args, model, offsets: bool, tool_block: bool = True):
    """The robot's error layout of the command line; says which measured frames have no mount for a
    tool block. ``tool_block`` False: no tool blocks (an estimated marker takes their place)."""
    if not tool_block or args.no_tool_block:
        return error_layout(model, offsets=offsets, tool=False)
    for frame in model.frames:
        if tool_carrier(model, frame) is None:
            print(f"modcal: note: frame {frame!r} is the link of a movable joint (no fixed joint of its own), so it "
                  "gets no tool block: it is taken as exactly that link's frame (no offset or tilt calibrated)",
                  file=sys.stderr)
    return error_layout(model, offsets=offsets, tool="auto")
