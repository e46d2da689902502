"""Which joints move the measured frames: the chains from the root, or the paths from a base frame
of the robot itself, the joint kinds that can be calibrated, and the hints that name frames."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import pinocchio as pin

from ..exceptions import ModcalError

JOINT_KINDS = {
    "JointModelRX": "revolute",
    "JointModelRY": "revolute",
    "JointModelRZ": "revolute",
    "JointModelRevoluteUnaligned": "revolute",
    "JointModelRUBX": "continuous",
    "JointModelRUBY": "continuous",
    "JointModelRUBZ": "continuous",
    "JointModelRevoluteUnboundedUnaligned": "continuous",
    "JointModelPX": "prismatic",
    "JointModelPY": "prismatic",
    "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic",
}


def names_hint(names: Iterable[str], limit: int = 40) -> str:
    names = list(names)
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names) - limit} more)" if len(names) > limit else "")


def frame_hint(name: str, names: Iterable[str], limit: int = 12) -> str:
    """For an unknown frame: all names when there are few, else the close ones (by spelling, or
    containing the name) and where to see them all."""
    names = list(dict.fromkeys(names))
    if len(names) <= limit:
        return f"frames of this model: {', '.join(names)}"
    text = str(name)
    import difflib  # (only for a name not found: 1 ms of every import otherwise)

    close = difflib.get_close_matches(text, names, n=5, cutoff=0.6)
    close += [n for n in names if text and text.lower() in n.lower() and n not in close][
        : 5 - len(close)
    ]
    guess = (
        f"did you mean {', '.join(map(repr, close))}? "
        if close
        else "no frame name is close to it; "
    )
    return f"{guess}`modcal frames ROBOT` lists the frames with the joints that move them"


def chain_joints(model: pin.Model, frame_ids: Sequence[int], base_id: int | None) -> set[int]:
    """The joints (indices) on the chains of ``frame_ids``: from the root, or on the path from
    the frame ``base_id`` (the joints both paths share move neither relative to the other)."""
    base = set() if base_id is None else set(model.supports[model.frames[base_id].parentJoint])
    return {
        j
        for fid in frame_ids
        for j in set(model.supports[model.frames[fid].parentJoint]) ^ base
        if j > 0
    }


def check_paths(
    model: pin.Model, frames: Sequence[str], frame_ids: Sequence[int], base: str, base_id: int
) -> None:
    """Every measured frame moves relative to ``base``: a movable joint lies between them."""
    for name, fid in zip(frames, frame_ids):
        if not chain_joints(model, [fid], base_id):
            raise ModcalError(
                f"measured frame {name!r} does not move relative to the base frame {base!r}: no "
                "movable joint lies on the path between them; measure a frame that a joint moves "
                "relative to the base (or another base)"
            )
