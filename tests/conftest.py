"""Shared fixtures: robots, the paper's cases, and small helpers that build truth models and
data."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.loading import example_robot_data_urdf, from_urdf_text, load_model

DATA = Path(__file__).parent / "data"

# robot name -> measured frame, for the example-robot-data arms used throughout the tests
ARMS = {
    "ur10": "tool0",
    "panda": "panda_hand_tcp",
    "tiago_no_hand": "arm_tool_link",
    "kinova": "j2s6s200_end_effector",
}


@pytest.fixture(scope="session")
def paper_cases() -> dict:
    return json.loads((DATA / "paper_cases.json").read_text())


def arm(name: str, frames=None):
    return load_model(name, frames or [ARMS[name]])


def ur10_with_marker(offset=(0.03, -0.02, 0.05)) -> str:
    """The example-robot-data UR10 URDF with a marker on a fixed joint off the wrist_3 axis."""
    path, _ = example_robot_data_urdf("ur10")
    text = path.read_text()
    marker = (
        f'<link name="marker"/><joint name="marker_joint" type="fixed"><parent link="tool0"/>'
        f'<child link="marker"/><origin xyz="{offset[0]} {offset[1]} '
        f'{offset[2]}" rpy="0 0 0"/></joint>'
    )
    return re.sub(r"</robot>\s*$", marker + "\n</robot>\n", text)


def perturbed(model, seed=0, error_m=1e-3, error_rad=1e-3, offset_rad=1e-3, tool=True):
    """A rigidly perturbed truth model (7-parameter errors) and the layout used."""
    rng = np.random.default_rng(seed)
    layout = error_layout(model, offsets=True, tool=tool)
    return apply_errors(model, random_errors(layout, rng, error_m, error_rad, offset_rad)), layout


def dataset(truth, n, seed, measure="pose", noise_m=0.0, noise_rad=0.0):
    rng = np.random.default_rng(seed)
    return simulate_measurements(
        truth, random_configurations(truth, n, rng), rng, measure, noise_m, noise_rad
    )


def paper_model(case: dict, frames=None):
    """The paper's chain as a URDF robot in metres; returns (model, movable joint indices,
    to_si)."""
    from modcal_pin.assembly.urdf_writer import chain_urdf

    P = np.array(case["T0_nominal"], dtype=float)
    P[:, :3, 3] *= 1e-3
    twists = np.array(case["twists"], dtype=float)
    types = case["joint_types"]
    limits = [(-10.0, 10.0) if t == "R" else (-1.0, 1.0) if t == "P" else (0.0, 0.0) for t in types]
    n = len(P)
    model = from_urdf_text(chain_urdf(P, twists, "paper", limits=limits), frames or [f"link{n}"])
    movable = [i for i, t in enumerate(types) if t in ("R", "P")]

    def joint_values(q_paper):
        q = np.asarray(q_paper, dtype=float)
        scale = np.array([1e-3 if t == "P" else 1.0 for t in types])
        return (q * scale)[..., movable]

    return model, joint_values


def paper_preset(case: dict) -> dict:
    """The paper's preset errors as {parameter name: SI value} (joint offsets included)."""
    out = {}
    for i, (delta, dq) in enumerate(zip(case["preset_delta"], case["preset_dq"]), start=1):
        for comp, value in zip(("dx", "dy", "dz", "rx", "ry", "rz"), delta):
            out[f"joint{i}.{comp}"] = value * (1e-3 if comp.startswith("d") else 1.0)
        if case["joint_types"][i - 1] in ("R", "P") and dq:
            out[f"joint{i}.dq"] = dq * (1e-3 if case["joint_types"][i - 1] == "P" else 1.0)
    return out


def to_mm(T):
    T = np.array(T, dtype=float)
    T[..., :3, 3] *= 1e3
    return T
