"""The meshcat view: scene content, the offline HTML, the live server's life cycle, the Chromium
PNG."""

from __future__ import annotations

import base64
import io
import os
import re
import select
import signal
import socket
import struct
import subprocess
import sys
import textwrap
import time
import urllib.request
from urllib.parse import urlparse

import coal
import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from modcal_pin.assembly.urdf_writer import JointSpec, LinkSpec, Shape, chain_urdf, urdf_document
from modcal_pin.engine.error_geometry import apply_errors
from modcal_pin.engine.error_model import error_layout
from modcal_pin.exceptions import InvalidValueError, ModcalError, UnknownNameError
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.planning.simulate import random_errors, simulate_measurements
from modcal_pin.robot.loading import from_urdf_text, load_model
from modcal_pin.view import chromium
from modcal_pin.view import html as view_html
from modcal_pin.view import png as view_png
from modcal_pin.view import scene as viz
from modcal_pin.view import server as view_server
from modcal_pin.view.geometry import robot_parts


def have_chromium() -> bool:
    try:
        return bool(chromium.find_chromium())
    except ModcalError:
        return False


HAVE_CHROMIUM = have_chromium()
needs_chromium = pytest.mark.skipif(
    not HAVE_CHROMIUM,
    reason="headless Chromium is not installed (apt-get install chromium); .ci/run installs it",
)
GHOST = (0.80, 0.475, 0.655)  # Okabe-Ito reddish purple


def at(x=0.0, y=0.0, z=0.0, rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    T[:3, 3] = x, y, z
    return T


def shapes_urdf() -> str:
    """A 3-joint arm drawn with boxes, cylinders and spheres in blues, greens and greys (no
    orange)."""
    links = [
        LinkSpec("base", (Shape("box", (0.3, 0.3, 0.1), at(z=0.05), (0.30, 0.30, 0.35, 1.0)),)),
        LinkSpec("link1", (Shape("cylinder", (0.05, 0.4), at(z=0.2), (0.20, 0.40, 0.80, 1.0)),)),
        LinkSpec("link2", (Shape("box", (0.5, 0.08, 0.08), at(x=0.25), (0.45, 0.47, 0.52, 1.0)),)),
        LinkSpec(
            "link3",
            (
                Shape("sphere", (0.06,), at(), (0.20, 0.60, 0.30, 1.0)),
                Shape(
                    "cylinder", (0.03, 0.1), at(x=0.05, rpy=(0, np.pi / 2, 0)), (0.2, 0.3, 0.7, 1.0)
                ),
            ),
        ),
        LinkSpec("tool", (Shape("sphere", (0.02,), at(), (0.1, 0.1, 0.6, 1.0)),)),
    ]
    joints = [
        JointSpec("j1", "revolute", "base", "link1", at(z=0.1), (0, 0, 1), -2.0, 2.0),
        JointSpec("j2", "revolute", "link1", "link2", at(z=0.4), (0, 1, 0), -2.0, 2.0),
        JointSpec("j3", "revolute", "link2", "link3", at(x=0.5), (0, 1, 0), 0.1, 2.0),
        JointSpec("tool_joint", "fixed", "link3", "tool", at(x=0.1)),
    ]
    return urdf_document("shapes", links, joints)


@pytest.fixture(scope="module")
def arm3():
    """(nominal, calibrated ghost with big errors incl. the tool block, data measured on another
    truth)."""
    model = from_urdf_text(shapes_urdf(), ["tool"])
    layout = error_layout(model, tool=True)
    rng = np.random.default_rng(3)
    calibrated = apply_errors(model, random_errors(layout, rng, 0.03, 0.06))
    truth = apply_errors(
        calibrated, random_errors(error_layout(calibrated, tool=True), rng, 1e-3, 1e-3)
    )
    data = simulate_measurements(
        truth, random_configurations(model, 12, rng), rng, "position", noise_m=2e-4
    )
    return model, calibrated, data


@pytest.fixture(scope="module")
def ur10():
    model = load_model("ur10", ["tool0"])
    rng = np.random.default_rng(0)
    calibrated = apply_errors(model, random_errors(error_layout(model, tool=True), rng, 0.02, 0.03))
    data = simulate_measurements(
        calibrated, random_configurations(model, 10, rng), rng, "position", noise_m=1e-3
    )
    return model, calibrated, data


def recorded(*args, **kwargs):
    recorder = view_html.SceneRecorder()
    info = viz.build_scene(view_html.meshcat.Visualizer(window=recorder), *args, **kwargs)
    return recorder, info


def node(recorder, path: str):
    current = recorder.tree
    for name in filter(None, path.split("/")):
        assert name in current, f"no node {path!r} (at {name!r}; children {list(current)})"
        current = current[name]
    return current


def transform(n) -> np.ndarray:
    return np.array(umsgpack.unpackb(n.transform)["matrix"]).reshape(4, 4).T


def obj(n) -> dict:
    return umsgpack.unpackb(n.object)["object"]


def commands(html: str) -> list[dict]:
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def without_uuids(value):
    if isinstance(value, dict):
        return {
            k: without_uuids(v)
            for k, v in value.items()
            if k not in ("uuid", "geometry", "material")
        }
    if isinstance(value, list):
        return [without_uuids(v) for v in value]
    return value


# -- the scene -------------------------------------------------------------------------------------
def test_scene_holds_robot_ghost_points_residuals_and_a_sentinel_last(arm3):
    model, calibrated, data = arm3
    recorder, info = recorded(model, calibrated, data)
    root = node(recorder, "meshcat/modcal")
    assert {"grid", "nominal", "ghost", "points", "predicted", "scale", "sentinel"} <= set(root)
    assert any(name.startswith("residuals_") for name in root)
    assert len(root["nominal"]) == 6 and set(root["ghost"]) == set(root["nominal"]) - {
        "base_0"
    }  # the moved parts
    ghost_material = obj(root["ghost"]["link2_0"])["materials"][0]
    assert viz.ViewOptions().ghost_color == GHOST
    assert (
        ghost_material["color"] == viz._color(GHOST) == 0xCC79A7
        and not ghost_material["transparent"]
    )
    assert ghost_material["opacity"] == pytest.approx(1.0)  # solid, not a translucent ghost
    solid = obj(root["nominal"]["link2_0"])["materials"][0]
    assert solid["color"] == viz._color((0.45, 0.47, 0.52)) and not solid["transparent"]
    assert info.ghost and info.geometry == "urdf" and info.n_points == len(data) == 12
    html = recorder.get_scene()
    assert commands(html)[-1]["path"] == viz.SENTINEL  # set last, also in the page


def test_each_robot_is_placed_by_its_own_kinematics(arm3):
    """Ghost visuals follow the calibrated joint and fixed-joint (tool) placements, solids the
    nominal."""
    model, calibrated, data = arm3
    recorder, info = recorded(model, calibrated, data)
    for role, m in (("nominal", model), ("ghost", calibrated)):
        pm = m.pinocchio_model()
        gm = pin.buildGeomFromUrdfString(pm, m.source_urdf, pin.GeometryType.VISUAL)
        pdata, gdata = pm.createData(), gm.createData()
        pin.forwardKinematics(pm, pdata, m.configurations(info.configuration)[0])
        pin.updateGeometryPlacements(pm, pdata, gm, gdata)
        for k, g in enumerate(gm.geometryObjects):
            if role == "ghost" and g.name == "base_0":
                assert "base_0" not in node(
                    recorder, "meshcat/modcal/ghost"
                )  # unmoved: not drawn twice
                continue
            drawn = transform(node(recorder, f"meshcat/modcal/{role}/{g.name}"))
            expected = gdata.oMg[k].homogeneous
            if role == "ghost":  # a hair smaller about its centre
                part = next(p for p in robot_parts(model)[0] if p.name == g.name)
                expected = expected @ viz.shrunk(part)
            if isinstance(g.geometry, coal.Cylinder):
                expected = expected @ viz._Y_TO_Z  # three.js cylinders are along y
            assert np.allclose(drawn, expected, atol=1e-12), (role, g.name)
    tool_nominal = transform(node(recorder, "meshcat/modcal/nominal/tool_0"))[:3, 3]
    tool_ghost = transform(node(recorder, "meshcat/modcal/ghost/tool_0"))[:3, 3]
    assert np.linalg.norm(tool_ghost - tool_nominal) > 0.01  # the ghost visibly differs


def test_residuals_go_from_the_calibrated_prediction_through_the_measurement(arm3):
    model, calibrated, data = arm3
    recorder, info = recorded(model, calibrated, data)
    predicted = calibrated.frame_placements(data.values_for(calibrated.joints))[:, :3, 3]
    residuals = data.positions - predicted
    assert info.max_residual_m == pytest.approx(np.max(np.linalg.norm(residuals, axis=1)))
    k = info.magnification
    assert k >= 1 and float(f"{k:.0e}") == k and str(int(f"{k:.0e}"[0])) in "125"  # a 1-2-5 number
    size = np.linalg.norm(np.ptp(np.vstack([data.positions, predicted]), axis=0)) / 2
    assert 0.02 * size <= k * info.max_residual_m <= 0.15 * size  # visible, not huge
    explicit = recorded(model, calibrated, data, viz.ViewOptions(magnification=7.0))[1]
    assert explicit.magnification == 7.0
    root = node(recorder, "meshcat/modcal")
    arrays = [
        obj(root[name])["geometries"][0]["data"]["attributes"]["position"]["array"].data
        for name in root
        if name.startswith("residuals_")
    ]  # one node per size class
    vertices = np.vstack([np.frombuffer(a, dtype=np.float32).reshape(-1, 3) for a in arrays])
    ends = predicted + k * residuals
    for end in ends:
        assert (
            np.min(np.linalg.norm(vertices - end, axis=1)) < 0.02
        )  # a tube reaches each magnified end


def test_configuration_given_from_data_or_zero_within_limits(arm3):
    model, calibrated, data = arm3
    given = recorded(model, options=viz.ViewOptions(configuration=(0.1, -0.2, 0.3)))[1]
    assert given.configuration == (0.1, -0.2, 0.3) and given.configuration_source == "given"
    from_data = recorded(model, data=data)[1]
    rows = data.values_for(model.joints)
    assert from_data.configuration_source == "data"
    assert any(np.allclose(from_data.configuration, row) for row in rows)
    zero = recorded(model)[1]
    assert zero.configuration_source == "zero" and zero.configuration == (
        0.0,
        0.0,
        0.1,
    )  # j3 limits [0.1, 2]
    assert not zero.ghost and zero.n_points == 0 and zero.max_residual_m is None


def test_camera_frames_the_robot_and_the_points(arm3):
    model, calibrated, data = arm3
    options = viz.ViewOptions()
    info = recorded(model, calibrated, data, options)[1]
    eye, target = np.array(info.camera_position), np.array(info.camera_target)
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    joints = [T[:3, 3] for T in model.frame_placements(np.array(info.configuration))]
    points = np.vstack([data.positions, joints])
    rel = points - eye
    depth = rel @ forward
    tan_v = np.tan(np.radians(viz.FOV_DEG) / 2)
    ndc_x = (rel @ right) / depth / (tan_v * options.width / options.height)
    ndc_y = (rel @ up) / depth / tan_v
    assert np.all(depth > 0) and np.all(np.abs(ndc_x) < 1) and np.all(np.abs(ndc_y) < 1)
    assert max(np.ptp(ndc_x), np.ptp(ndc_y)) > 0.6  # and fills a good part of it


def test_robot_without_visuals_is_a_stick_figure():
    T = np.array([at(z=0.3), at(x=0.4), at(x=0.3)])
    twists = np.array([[0, 0, 0, 0, 0, 1.0], [0, 0, 0, 0, 1.0, 0], [0, 0, 0, 0, 0, 0]])
    model = from_urdf_text(chain_urdf(T, twists), ["link3"])
    calibrated = apply_errors(
        model, random_errors(error_layout(model, tool=False), np.random.default_rng(1), 0.02, 0.02)
    )
    recorder, info = recorded(model, calibrated)
    assert info.geometry == "skeleton"
    for role in ("nominal", "ghost"):
        assert (
            obj(node(recorder, f"meshcat/modcal/{role}"))["geometries"][0]["type"]
            == "BufferGeometry"
        )


def binary_stl(path, size=1.0):
    """A cube (edge ``size``, centred) as binary STL."""
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]) * size
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    triangles = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    body = b"".join(struct.pack("<12fH", 0, 0, 0, *v[i], *v[j], *v[k], 0) for i, j, k in triangles)
    path.write_bytes(b"\0" * 80 + struct.pack("<I", len(triangles)) + body)


def test_package_meshes_are_found_scaled_and_missing_ones_reported(tmp_path, caplog):
    (tmp_path / "my_robot" / "meshes").mkdir(parents=True)
    binary_stl(tmp_path / "my_robot" / "meshes" / "cube.stl")
    text = """<robot name="m"><link name="base"><visual><geometry>
      <mesh filename="package://my_robot/meshes/cube.stl" scale="0.2 0.1 0.4"/></geometry></visual>
      </link>
      <link name="a"><visual><geometry><mesh filename="package://gone/meshes/x.stl"/></geometry></visual>
      <visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>
      <joint name="j" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.5"/>
      <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    model = from_urdf_text(text, ["a"], package_dirs=(str(tmp_path),))
    with caplog.at_level("WARNING"):
        recorder, info = recorded(model)
    assert info.missing_meshes == ("package://gone/meshes/x.stl",)
    assert "1 mesh file of 1 link not found" in caplog.text and "the package gone" in caplog.text
    nominal = node(recorder, "meshcat/modcal/nominal")
    assert set(nominal) == {"base_0", "a_0"}  # the lost mesh goes, the box stays
    assert obj(nominal["a_0"])["geometries"][0]["type"] == "BoxGeometry"
    mesh = obj(nominal["base_0"])["geometries"][0]["data"]["attributes"]["position"]
    vertices = np.frombuffer(mesh["array"].data, dtype=np.float32).reshape(-1, 3)
    assert np.allclose(np.ptp(vertices, axis=0), [0.2, 0.1, 0.4], atol=1e-6)


def test_live_server_scene_is_the_recorded_scene(arm3, servers):
    """The in-process recorder writes the same page as meshcat's server does for the same
    commands."""
    model, calibrated, data = arm3
    offline, _ = view_html.scene_html(
        model, calibrated, data, viz.ViewOptions(legend=False)
    )  # the page's own
    with view_server.serve(model, calibrated, data):
        live = servers[0][3].window.get_scene()
    assert len(commands(live)) == len(commands(offline)) > 10
    assert without_uuids(commands(live)) == without_uuids(commands(offline))
    strip = re.compile(r'fetch\("data:[^"]*"\)')
    assert strip.sub("", live) == strip.sub("", offline)


# -- the HTML file ---------------------------------------------------------------------------------
def test_html_file_is_self_contained(tmp_path, arm3, capfd):
    model, calibrated, data = arm3
    info = view_html.write_html(tmp_path / "view.html", model, calibrated, data)
    assert capfd.readouterr() == ("", "")  # the library prints nothing
    html = (tmp_path / "view.html").read_text()
    assert info.html_path == str(tmp_path / "view.html") and "MeshCat.Viewer" in html
    assert not re.search(
        r"""<(script|link|img|iframe)\b[^>]*\b(src|href)\s*=""", html, re.I
    )  # nothing loaded
    assert not re.search(r"""url\(\s*['"]?https?:""", html, re.I) and "@import" not in html
    scene_part = html.split("new MeshCat.Viewer", 1)[1]
    assert scene_part.count("fetch(") == scene_part.count('fetch("data:') > 0  # only inline data
    assert not list(tmp_path.glob(".view.html.*"))  # written atomically, no leftovers


@needs_chromium
@pytest.mark.slow
def test_html_file_renders_with_the_network_disabled(tmp_path, ur10):
    """The written page itself (meshcat's async loading, package:// meshes inlined), in Chromium
    with no network at all: in an empty network namespace when possible, always with requests
    blocked."""
    model, calibrated, data = ur10
    view_html.write_html(tmp_path / "ur10.html", model, calibrated, data)
    executable = chromium.find_chromium()
    if subprocess.run(["unshare", "-n", "true"], capture_output=True).returncode == 0:
        wrapper = tmp_path / "chromium-offline"
        wrapper.write_text(f'#!/bin/sh\nexec unshare -n "{executable}" "$@"\n')
        wrapper.chmod(0o755)
        executable = str(wrapper)
    image = pixels(chromium.screenshot(tmp_path / "ur10.html", 640, 480, executable))
    assert differs_from(image, (255, 255, 255)).mean() > 0.05
    assert ghost_like(image).sum() > 500


# -- the PNG in real Chromium ----------------------------------------------------------------------
def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def differs_from(image: np.ndarray, rgb) -> np.ndarray:
    return np.abs(image - np.array(rgb)).sum(axis=2) > 30


def ghost_like(image: np.ndarray) -> np.ndarray:
    """Pixels of the calibrated robot's reddish purple, shaded: hue 305..345 deg."""
    r, g, b = (image[..., k] / 255.0 for k in range(3))
    mx, mn = np.max(image, axis=2) / 255.0, np.min(image, axis=2) / 255.0
    with np.errstate(invalid="ignore", divide="ignore"):
        hue = np.where(mx == r, (60 * (g - b) / (mx - mn)) % 360, -1.0)
        saturation = np.where(mx > 0, (mx - mn) / mx, 0.0)
    return (hue >= 305) & (hue <= 345) & (saturation > 0.2) & (mx > 0.35)


@needs_chromium
@pytest.mark.slow
def test_png_shows_robot_and_ghost(tmp_path, arm3):
    model, calibrated, data = arm3
    options = viz.ViewOptions(width=800, height=600, grid=False, background=(1.0, 1.0, 1.0))
    start = time.monotonic()
    info = view_png.render_png(tmp_path / "view.png", model, calibrated, data, options)
    elapsed = time.monotonic() - start
    image = pixels((tmp_path / "view.png").read_bytes())
    assert image.shape == (600, 800, 3) and info.png_path == str(tmp_path / "view.png")
    seen = differs_from(image, (255, 255, 255))
    assert seen.mean() > 0.03, f"only {seen.mean():.1%} of the pixels show anything"
    rows, cols = np.nonzero(seen)
    assert (
        rows.min() > 0 and cols.min() > 0 and rows.max() < 599 and cols.max() < 799
    )  # all in the frame
    assert max(np.ptp(rows) / 600, np.ptp(cols) / 800) > 0.5  # and filling it
    ghost = ghost_like(image).sum()
    view_png.render_png(tmp_path / "solid.png", model, None, data, options)
    without = ghost_like(pixels((tmp_path / "solid.png").read_bytes())).sum()
    assert ghost > 2000 and without < 0.05 * ghost, (ghost, without)
    assert elapsed < 30


@needs_chromium
@pytest.mark.slow
def test_png_of_a_meshed_robot(tmp_path, ur10):
    """UR10 from example-robot-data: Collada meshes through package://, solid grey and orange
    ghost."""
    model, calibrated, data = ur10
    options = viz.ViewOptions(grid=False)
    view_png.render_png(tmp_path / "ur10.png", model, calibrated, data, options)
    image = pixels((tmp_path / "ur10.png").read_bytes())
    assert image.shape == (960, 1280, 3)
    grey = (np.abs(image - np.array([158, 163, 173])).sum(axis=2) < 60) & ~ghost_like(image)
    assert differs_from(image, (255, 255, 255)).mean() > 0.02
    assert ghost_like(image).sum() > 2000 and grey.sum() > 2000


def test_missing_chromium_says_how_to_install(tmp_path, arm3, monkeypatch):
    model = arm3[0]
    with pytest.raises(ModcalError, match="apt-get install chromium"):
        view_png.render_png(
            tmp_path / "x.png", model, renderer=view_png.Renderer(str(tmp_path / "no-chromium"))
        )
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr(chromium, "CHROMIUM_FALLBACK", str(tmp_path / "none"))
    with pytest.raises(ModcalError, match="apt-get install chromium"):
        view_png.render_png(tmp_path / "x.png", model)
    assert not (tmp_path / "x.png").exists()


def fake_chromium(tmp_path, body: str) -> str:
    script = tmp_path / "fake-chromium"
    script.write_text(
        f'#!/bin/sh\necho $$ > "{tmp_path}/pid"\nprintf "%s\\n" "$@" > "{tmp_path}/args"\n{body}\n'
    )
    script.chmod(0o755)
    return str(script)


@pytest.mark.slow
def test_chromium_that_hangs_or_fails_is_cleaned_up(tmp_path, arm3):
    page = tmp_path / "page.html"
    page.write_text("<html></html>")
    start = time.monotonic()
    with pytest.raises(ModcalError, match="within 1 s"):
        chromium.screenshot(page, 320, 240, fake_chromium(tmp_path, "exec sleep 30"), timeout_s=1)
    assert time.monotonic() - start < 10
    assert_gone(int((tmp_path / "pid").read_text()), ())
    args = (tmp_path / "args").read_text().split("\n")
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--proxy-server=127.0.0.1:9",
        "--window-size=320,240",
    ):
        assert flag in args
    profile = next(a for a in args if a.startswith("--user-data-dir=")).split("=", 1)[1]
    assert not os.path.exists(os.path.dirname(profile))  # the fresh profile is removed
    with pytest.raises(ModcalError, match="exited with code 3"):
        chromium.screenshot(page, 320, 240, fake_chromium(tmp_path, "echo broken >&2; exit 3"))
    with pytest.raises(ModcalError, match="within 1 s|exited"):
        view_png.render_png(
            tmp_path / "x.png",
            arm3[0],
            renderer=view_png.Renderer(fake_chromium(tmp_path, "exec sleep 30"), timeout_s=1),
        )
    assert not (tmp_path / "x.png").exists()


# -- the live server -------------------------------------------------------------------------------
@pytest.fixture
def servers(monkeypatch):
    started = []

    class Recording(view_server.LiveServer):
        def __init__(self, *args):
            super().__init__(*args)
            started.append(
                (self.pid, urlparse(self.web_url).port, int(self.zmq_url.rsplit(":", 1)[1]), self)
            )

    monkeypatch.setattr(view_server, "LiveServer", Recording)
    return started


def gone(pid: int, ports) -> bool:
    """The process is dead (a zombie not yet reaped by init counts as dead) and the ports are
    closed."""
    try:
        os.kill(pid, 0)
        with open(f"/proc/{pid}/stat") as stat:
            if stat.read().rsplit(")", 1)[1].split()[0] != "Z":
                return False
    except (ProcessLookupError, FileNotFoundError):
        pass
    with socket.socket() as s:
        s.settimeout(1)
        return all(s.connect_ex(("127.0.0.1", port)) != 0 for port in ports)


def assert_gone(pid, ports):
    deadline = time.monotonic() + 5
    while not gone(pid, ports) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert gone(pid, ports), f"meshcat server {pid} still there"


@pytest.mark.parametrize("ending", ["normal", "error", "interrupt"])
def test_serve_always_stops_the_server(arm3, servers, capfd, ending):
    model, calibrated, data = arm3
    raised = {"normal": None, "error": RuntimeError, "interrupt": KeyboardInterrupt}[ending]
    with pytest.raises(raised) if raised else _nothing():
        with view_server.serve(model, calibrated, data) as url:
            page = urllib.request.urlopen(url, timeout=10).read().decode()
            assert "meshcat" in page.lower() and url.startswith("http://127.0.0.1:")
            if raised:
                raise raised("stop")
    pid, web_port, zmq_port, _ = servers[0]
    assert_gone(pid, (web_port, zmq_port))
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # the library prints nothing


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGKILL])
def test_server_dies_with_a_killed_parent(tmp_path, how):
    """Killed from outside: SIGTERM runs the clean-up; even SIGKILL takes the server along
    (Linux)."""
    if how == signal.SIGKILL and not sys.platform.startswith("linux"):
        pytest.skip("parent-death signal is Linux only")
    script = textwrap.dedent("""
        import sys, time
        from modcal_pin.view import server as view_server
        from tests_viz_helper import model
        class Recording(view_server.LiveServer):
            def __init__(self, *a):
                super().__init__(*a)
                print(self.pid, self.web_url, flush=True)
        view_server.LiveServer = Recording
        with view_server.serve(model()) as url:
            time.sleep(60)
    """)
    (tmp_path / "tests_viz_helper.py").write_text(
        "from modcal_pin.robot.loading import from_urdf_text\n"
        f"def model():\n    return from_urdf_text({shapes_urdf()!r}, ['tool'])\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(tmp_path)),
    )
    try:
        ready, _, _ = select.select([child.stdout], [], [], 60)
        assert ready, "the child did not start a server within 60 s"
        pid, url = child.stdout.readline().split()
        os.kill(child.pid, how)
        child.wait(timeout=20)
        assert_gone(int(pid), (urlparse(url).port,))
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()


# -- bad input -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(ghost_opacity=0.0), "ghost opacity"),
        (dict(ghost_opacity=1.5), "ghost opacity"),
        (dict(ghost_color=(1.0, 2.0, 0.0)), "ghost colour"),
        (dict(background="white"), "background colour"),
        (dict(magnification=0.0), "magnification"),
        (dict(magnification=float("nan")), "magnification"),
        (dict(width=10), "width"),
        (dict(height=2.5), "height"),
        (dict(configuration=("a", "b")), "configuration"),
        (dict(configuration=(0.0, float("nan"))), "configuration"),
    ],
)
def test_bad_options(kwargs, message):
    with pytest.raises(InvalidValueError, match=message):
        viz.ViewOptions(**kwargs)


def test_bad_scene_input(arm3, ur10, tmp_path, servers):
    model, calibrated, data = arm3
    with pytest.raises(
        InvalidValueError, match=r"2 values; the robot has 3 chain joints \['j1', 'j2', 'j3'\]"
    ):
        view_html.write_html(
            tmp_path / "a.html", model, options=viz.ViewOptions(configuration=(0.0, 1.0))
        )
    missing_joint = MeasurementSet(("j1", "j2"), np.zeros((2, 2)), np.zeros((2, 3)))
    with pytest.raises(UnknownNameError, match="j3"):
        view_html.write_html(tmp_path / "a.html", model, data=missing_joint)
    empty = MeasurementSet(("j1", "j2", "j3"), np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(InvalidValueError, match="no measured positions"):
        view_html.write_html(tmp_path / "a.html", model, data=empty)
    with pytest.raises(InvalidValueError, match="MeasurementSet"):
        view_html.write_html(tmp_path / "a.html", model, data=np.zeros((3, 3)))
    with pytest.raises(InvalidValueError, match="same robot"):
        view_html.write_html(tmp_path / "a.html", model, ur10[0])
    with pytest.raises(InvalidValueError, match="KinematicModel"):
        view_html.write_html(tmp_path / "a.html", "ur10")
    with pytest.raises(ModcalError, match="does not exist"):
        view_html.write_html(tmp_path / "no" / "a.html", model)
    with pytest.raises(InvalidValueError, match="configuration"):
        with view_server.serve(model, options=viz.ViewOptions(configuration=(1.0,))):
            pass
    assert servers == [] and not list(tmp_path.iterdir())  # nothing started, nothing written


def test_small_calibrations_are_exaggerated_in_the_ghost_and_the_factor_reported():
    model = from_urdf_text(shapes_urdf(), ["tool"])
    layout = error_layout(model, tool=True)
    calibrated = apply_errors(model, random_errors(layout, np.random.default_rng(5), 1e-4, 1e-4))
    true_scale = viz.prepare_scene(model, calibrated, options=viz.ViewOptions(exaggeration=1)).info
    auto = viz.prepare_scene(model, calibrated).info
    assert true_scale.exaggeration == 1.0 and auto.exaggeration >= 20
    rec_true, _ = recorded(model, calibrated, options=viz.ViewOptions(exaggeration=1))
    rec_auto, _ = recorded(model, calibrated)
    nominal_tool = transform(node(rec_true, "meshcat/modcal/nominal/tool_0"))[:3, 3]
    moved_true = transform(node(rec_true, "meshcat/modcal/ghost/tool_0"))[:3, 3] - nominal_tool
    moved_auto = transform(node(rec_auto, "meshcat/modcal/ghost/tool_0"))[:3, 3] - nominal_tool
    assert np.linalg.norm(moved_auto) == pytest.approx(
        auto.exaggeration * np.linalg.norm(moved_true), rel=0.05
    )
    with pytest.raises(InvalidValueError, match="exaggeration 0.5"):
        viz.ViewOptions(exaggeration=0.5)
