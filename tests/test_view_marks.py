"""The view says what it shows: residuals coloured against the noise, a row highlighted, a scale
bar, and a legend with the factors and the RMS written in the picture."""

from __future__ import annotations

import re

import numpy as np
import pytest
from test_viz import have_chromium, node, obj, pixels, recorded, shapes_urdf

from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.exceptions import InvalidValueError
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.view import html as view_html
from modcal_pin.view import png as view_png
from modcal_pin.view.marks import NOISE_BOUND, RESIDUAL_STEP, residual_classes
from modcal_pin.view.options import ViewOptions

NOISE_M = 2e-4


@pytest.fixture(scope="module")
def arm():
    """(nominal, calibrated, data measured on a truth 1 mm / 1 mrad away from the calibrated
    robot)."""
    model = from_urdf_text(shapes_urdf(), ["tool"])
    rng = np.random.default_rng(7)
    calibrated = apply_errors(model, random_errors(error_layout(model, tool=True), rng, 0.02, 0.04))
    truth = apply_errors(
        calibrated, random_errors(error_layout(calibrated, tool=True), rng, 1e-3, 1e-3)
    )
    data = simulate_measurements(
        truth, random_configurations(model, 30, rng), rng, "position", noise_m=NOISE_M
    )
    return model, calibrated, data


def _lengths(calibrated, data) -> np.ndarray:
    predicted = calibrated.frame_placements(data.values_for(calibrated.joints))[:, :3, 3]
    return np.linalg.norm(data.positions - predicted, axis=1)


def test_residual_classes_follow_the_noise_bound():
    bound = NOISE_BOUND * NOISE_M
    lengths = np.array([0.2, 0.99, 1.01, RESIDUAL_STEP - 0.01, RESIDUAL_STEP + 0.01, 50.0]) * bound
    assert residual_classes(lengths, bound).tolist() == [0, 0, 1, 1, 2, 2]


def test_residuals_are_drawn_by_size_class_against_the_noise(arm):
    model, calibrated, data = arm
    lengths = _lengths(calibrated, data)
    noise = (
        float(np.quantile(lengths, 0.4)) / NOISE_BOUND
    )  # a noise figure that splits the residuals
    recorder, info = recorded(model, calibrated, data, ViewOptions(noise_m=noise))
    classes = residual_classes(lengths, NOISE_BOUND * noise)
    assert info.residual_bound_basis == "noise" and info.residual_bound_m == pytest.approx(
        NOISE_BOUND * noise
    )
    assert info.residual_counts == tuple(int(np.sum(classes == k)) for k in range(3))
    assert len(set(classes)) >= 2  # the data make more than one class
    root = node(recorder, "meshcat/modcal")
    drawn = {int(name[-1]) for name in root if name.startswith("residuals_")}
    assert drawn == set(classes.tolist())
    colours = {obj(root[f"residuals_{k}"])["materials"][0]["color"] for k in drawn}
    assert len(colours) == len(drawn)  # one colour a class
    relative = recorded(model, calibrated, data)[1]  # no noise given: against the RMS
    assert relative.residual_bound_basis == "RMS"
    assert relative.residual_bound_m == pytest.approx(
        np.sqrt(np.mean(_lengths(calibrated, data) ** 2))
    )


def test_pose_row_draws_the_robots_at_that_row_and_highlights_its_residual(arm):
    model, calibrated, data = arm
    row = 11
    recorder, info = recorded(
        model, calibrated, data, ViewOptions(pose_row=row, magnification=20.0)
    )
    assert (
        info.configuration == tuple(data.values_for(model.joints)[row])
        and info.configuration_source == "data row"
    )
    assert info.pose_residual_m == pytest.approx(_lengths(calibrated, data)[row])
    root = node(recorder, "meshcat/modcal")
    vertices = np.frombuffer(
        obj(root["highlight"])["geometries"][0]["data"]["attributes"]["position"]["array"].data,
        dtype=np.float32,
    ).reshape(-1, 3)
    predicted = calibrated.frame_placements(data.values_for(calibrated.joints)[row : row + 1])[
        0, :3, 3
    ]
    end = predicted + 20.0 * (data.positions[row] - predicted)
    assert (
        np.min(np.linalg.norm(vertices - end, axis=1)) < 0.02
    )  # the highlighted tube is that row's
    with pytest.raises(InvalidValueError, match="pose row 30: the data have 30 rows"):
        recorded(model, calibrated, data, ViewOptions(pose_row=30))
    with pytest.raises(InvalidValueError, match="not both"):
        ViewOptions(pose_row=1, configuration=(0.0, 0.0, 0.0))
    with pytest.raises(InvalidValueError, match="pose row"):
        ViewOptions(pose_row=-1)


def test_the_legend_writes_the_factors_scale_and_rms_into_the_page(arm):
    model, calibrated, data = arm
    page, info = view_html.scene_html(
        model, calibrated, data, ViewOptions(noise_m=NOISE_M, caption=("a note",))
    )
    legend = re.search(r'<div id="modcal-legend".*?</div>', page, re.S).group(0)
    text = re.sub(r"<[^>]+>", " ", legend)
    assert (
        f"changes exaggerated x{info.exaggeration:g}" in text
        and f"magnified x{info.magnification:g}" in text
    )
    assert f"nominal {info.rms_nominal_m * 1e3:.4f} mm" in text
    assert f"calibrated {info.rms_calibrated_m * 1e3:.4f} mm" in text
    assert f"grid squares: {info.scale_m * 1e3:g} mm" in text and "a note" in text
    assert f"measured points ({len(data)})" in text and "99 % of pure noise" in text
    assert info.rms_calibrated_m == pytest.approx(np.sqrt(np.mean(_lengths(calibrated, data) ** 2)))
    plain, _ = view_html.scene_html(model, calibrated, data, ViewOptions(legend=False))
    assert "modcal-legend" not in plain


@pytest.mark.skipif(
    not have_chromium(), reason="headless Chromium is not installed (apt-get install chromium)"
)
@pytest.mark.slow
def test_the_legend_and_scale_bar_are_in_the_png(arm, tmp_path):
    model, calibrated, data = arm
    options = dict(width=800, height=600, grid=False)
    view_png.render_png(tmp_path / "with.png", model, calibrated, data, ViewOptions(**options))
    view_png.render_png(
        tmp_path / "without.png", model, calibrated, data, ViewOptions(legend=False, **options)
    )
    with_legend, without = (
        pixels((tmp_path / f"{n}.png").read_bytes()) for n in ("with", "without")
    )
    corner = (slice(10, 160), slice(10, 330))  # where the legend box sits
    dark = [
        int((np.abs(image[corner]).sum(axis=2) < 200).sum()) for image in (with_legend, without)
    ]
    assert dark[0] > 400 and dark[0] > 4 * dark[1], dark  # its text is drawn in the picture
