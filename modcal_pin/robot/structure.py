"""The kinematic tree of a Pinocchio model as read-only arrays: frames, joints, placements,
twists."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

FRAME_KINDS = {
    pin.BODY: "body",
    pin.JOINT: "joint",
    pin.FIXED_JOINT: "fixed_joint",
    pin.OP_FRAME: "op_frame",
    pin.SENSOR: "sensor",
}


def frozen(array: ArrayLike) -> np.ndarray:
    array = np.array(array)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Chain:
    """A branch of the kinematic tree: ``joints`` one after the other (joint indices, the first
    one's parent is ``after``, 0 for the root) with no branching inside; ``frames[k]`` are the
    frames carried by ``joints[k]`` (frame indices: links, fixed joints and frames placed on its
    link), moved by that joint and every joint before it. The root chain starts with joint 0 (the
    universe), whose frames move with nothing."""

    after: int
    joints: tuple[int, ...]
    frames: tuple[tuple[int, ...], ...]


@dataclass(frozen=True, eq=False, repr=False)
class Structure:
    """A model's kinematic tree as read-only arrays, in Pinocchio's numbering (frame 0 and joint 0
    are the universe). Frames: ``frame_names``, ``frame_kinds`` ("body", "joint", "fixed_joint",
    "op_frame", "sensor"), ``frame_parent_frame`` and ``frame_parent_joint`` (F,), and
    ``frame_placements`` (F, 4, 4), each frame in its parent joint's frame (fixed joints are merged
    into these, as Pinocchio does). Joints: ``joint_names``, ``joint_parents`` (J,),
    ``joint_placements`` (J, 4, 4), each joint at q = 0 in its parent joint's frame, and
    ``joint_twists`` (J, 6), the unit motion of each one-degree-of-freedom joint in its own frame
    (linear first; zeros for the universe), ``joint_types`` Pinocchio's joint model names
    ("JointModelRZ", ...)."""

    frame_names: tuple[str, ...]
    frame_kinds: tuple[str, ...]
    frame_parent_frame: np.ndarray
    frame_parent_joint: np.ndarray
    frame_placements: np.ndarray
    joint_names: tuple[str, ...]
    joint_parents: np.ndarray
    joint_placements: np.ndarray
    joint_twists: np.ndarray
    joint_types: tuple[str, ...]

    @classmethod
    def of(cls, model: pin.Model) -> Structure:
        data = model.createData()
        pin.forwardKinematics(
            model, data, pin.neutral(model)
        )  # joint motion subspaces: the unit twists
        twists = [np.zeros(6)] + [
            np.array(data.joints[j].S).reshape(-1, 6)[0] if model.joints[j].nv == 1 else np.zeros(6)
            for j in range(1, model.njoints)
        ]
        frames = list(model.frames)
        return cls(
            tuple(f.name for f in frames),
            tuple(FRAME_KINDS.get(f.type, "other") for f in frames),
            frozen([f.parentFrame for f in frames]),
            frozen([f.parentJoint for f in frames]),
            frozen([f.placement.homogeneous for f in frames]),
            tuple(model.names),
            frozen(model.parents),
            frozen([M.homogeneous for M in model.jointPlacements]),
            frozen(twists),
            tuple(j.shortname() for j in model.joints),
        )

    def frame(self, name: str, kind: str) -> int | None:
        """Index of the frame called ``name`` of ``kind``, or None."""
        return next(
            (
                f
                for f, (n, k) in enumerate(zip(self.frame_names, self.frame_kinds))
                if n == name and k == kind
            ),
            None,
        )

    @cached_property
    def parents_first(self) -> tuple[int, ...]:
        """Frame indices ordered so that every frame comes after its parent frame."""
        order: list[int] = []
        seen: set[int] = set()
        for f in range(len(self.frame_names)):
            path = []
            while f not in seen:
                seen.add(f)
                path.append(f)
                parent = int(self.frame_parent_frame[f])
                if parent == f:
                    break
                f = parent
            order.extend(reversed(path))
        return tuple(order)

    def ancestors(self, frame: int) -> set[int]:
        """Frames on the path from the root to ``frame`` (through joints), itself included."""
        out: set[int] = set()
        while frame not in out:
            out.add(frame)
            frame = int(self.frame_parent_frame[frame])
        return out

    def chains(self) -> tuple[Chain, ...]:
        """The tree cut into unbranched chains, depth first from the root: a chain ends at a joint
        with no child joint (a leaf) or with several (each child starts a chain of its own)."""
        children: dict[int, list[int]] = {j: [] for j in range(len(self.joint_names))}
        for j in range(1, len(self.joint_names)):
            children[int(self.joint_parents[j])].append(j)
        carried: dict[int, list[int]] = {j: [] for j in children}
        for f in range(1, len(self.frame_names)):
            if (
                self.frame_kinds[f] != "joint"
            ):  # a joint's own frame carries its name, listed as the joint
                carried[int(self.frame_parent_joint[f])].append(f)
        out, starts = [], [(0, 0)]
        while starts:
            after, joint = starts.pop()
            joints = [joint]
            while len(children[joints[-1]]) == 1:
                joints.append(children[joints[-1]][0])
            out.append(Chain(after, tuple(joints), tuple(tuple(carried[j]) for j in joints)))
            starts.extend((joints[-1], child) for child in reversed(children[joints[-1]]))
        return tuple(out)
