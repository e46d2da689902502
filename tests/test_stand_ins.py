"""A robot is always drawn: links whose meshes are missing get cylinders and their collision shapes."""

from __future__ import annotations

import io
import logging
from pathlib import Path

import numpy as np
import pytest

from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.view import chromium
from modcal_pin.view.geometry import robot_parts
from modcal_pin.view.options import ViewOptions
from modcal_pin.view.png import render_png
from modcal_pin.view.stand_ins import STAND_IN_RGBA, along

TIAGO = Path(__file__).parent.parent / "examples" / "data" / "tiago" / "tiago_48_schunk.urdf"
ARM_LINKS = [f"arm_{k}_link" for k in range(1, 8)]


def have_chromium() -> bool:
    try:
        return bool(chromium.find_chromium())
    except Exception:
        return False


@pytest.fixture(scope="module")
def tiago(tmp_path_factory):
    """TIAGo with none of its mesh packages to be found (only an empty folder is searched)."""
    empty = tmp_path_factory.mktemp("no_packages")
    return from_urdf_text(TIAGO.read_text(), ["wrist_ft_tool_link"], package_dirs=(str(empty),))


def test_links_without_meshes_get_sticks_and_collision_shapes_and_one_warning(tiago, caplog):
    with caplog.at_level(logging.WARNING, logger="modcal_pin"):
        parts, missing = robot_parts(tiago)
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "\n" not in warnings[0].getMessage()
    message = warnings[0].getMessage()
    assert f"{len(set(missing))} mesh files" in message and "--package-dir" in message
    assert (
        "tiago_description" in message and "package://" not in message
    )  # a count and a hint, no list
    sticks = [p for p in parts if "_stand_in_" in p.name and p.kind == "cylinder"]
    assert {p.frame[0] for p in sticks} >= set(
        ARM_LINKS[:5]
    )  # arm_6 and arm_7 end where their child starts
    assert all(p.rgba == STAND_IN_RGBA for p in sticks)
    collision = [
        p
        for p in parts
        if np.allclose(p.rgba, STAND_IN_RGBA, atol=1e-6) and "_stand_in_" not in p.name
    ]
    assert len(collision) >= 10 and {p.kind for p in collision} <= {"box", "cylinder", "sphere"}
    assert {"wheel_left_link", "torso_fixed_link"} <= {p.name.rsplit("_", 1)[0] for p in collision}


def test_a_stick_runs_from_the_link_origin_to_the_child_joint():
    end = np.array([0.1, -0.2, 0.3])
    T = along(end)
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3)) and np.isclose(
        np.linalg.det(T[:3, :3]), 1
    )
    half = np.linalg.norm(end) / 2
    for sign, expected in ((-1, np.zeros(3)), (1, end)):  # the cylinder's two end faces
        assert np.allclose(T[:3, :3] @ [0, 0, sign * half] + T[:3, 3], expected)


@pytest.mark.skipif(
    not have_chromium(), reason="headless Chromium is not installed (apt-get install chromium)"
)
@pytest.mark.slow
def test_the_png_shows_the_arm_of_a_robot_whose_meshes_are_missing(tiago, tmp_path):
    from PIL import Image

    render_png(
        tmp_path / "tiago.png", tiago, options=ViewOptions(width=640, height=480, grid=False)
    )
    image = np.asarray(
        Image.open(io.BytesIO((tmp_path / "tiago.png").read_bytes())).convert("RGB")
    ).astype(int)
    drawn = np.abs(image - 255).sum(axis=2) > 30
    grey = (
        (np.ptp(image, axis=2) < 40)
        & (image.mean(axis=2) > 50)
        & (image.mean(axis=2) < 200)
        & (image[..., 2] >= image[..., 0])
    )  # the stand-ins' bluish mid grey
    assert drawn.mean() > 0.08, f"only {drawn.mean():.1%} of the picture is drawn"
    assert grey.mean() > 0.04, f"only {grey.mean():.1%} of the picture shows the stand-ins"
    rows, cols = np.nonzero(grey)
    assert (
        np.ptp(rows) > 0.3 * image.shape[0] and np.ptp(cols) > 0.3 * image.shape[1]
    )  # spread out: an arm
