"""The report page: the report's rows, the page's figures and text, bad input, and the page in Chromium."""

from __future__ import annotations

import csv
import html
import io
import json
import re
import socket
import subprocess
import threading

import numpy as np
import pytest

from modcal_pin.cli import main
from modcal_pin.view import chromium

OUTLIER_ROW = 7


EXTERNAL_RESOURCE = re.compile(
    r"""(?:\b(?:src|href|srcset|action|data)\s*=\s*["']?\s*(?:https?:)?//)"""
    r"""|(?:url\(\s*["']?\s*(?:https?:)?//)|(?:@import)""",
    re.I,
)


def external_references(text: str) -> list[str]:
    """Places in an HTML text that would load something over the network (empty for a
    self-contained page), looked for in the text and in it unescaped (the view's ``srcdoc``)."""
    return [
        t[max(0, m.start() - 40) : m.end() + 40]
        for t in (text, html.unescape(text))
        for m in EXTERNAL_RESOURCE.finditer(t)
    ]


def have_chromium() -> bool:
    try:
        return bool(chromium.find_chromium())
    except Exception:
        return False


needs_chromium = pytest.mark.skipif(
    not have_chromium(),
    reason="headless Chromium is not installed (apt-get install chromium); .ci/run installs it",
)


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _shift_row(path, row: int, metres: float) -> None:
    """Move the measured x of one data row by ``metres``: a bad measurement."""
    with open(path, newline="") as handle:
        table = list(csv.reader(handle))
    column = table[0].index("x")
    table[row + 1][column] = repr(float(table[row + 1][column]) + metres)
    with open(path, "w", newline="") as handle:
        csv.writer(handle).writerows(table)


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """A UR10 calibration from simulated poses with one bad row: (folder, printed stdout, report dict)."""
    folder = tmp_path_factory.mktemp("report")
    assert (
        main(
            [
                "simulate",
                "ur10",
                "--tool",
                "tool0",
                "--poses",
                "40",
                "--seed",
                "5",
                "--validation-poses",
                "20",
                "--validation-out",
                str(folder / "valid.csv"),
                "-o",
                str(folder / "data.csv"),
            ]
        )
        == 0
    )
    _shift_row(folder / "data.csv", OUTLIER_ROW, 0.004)
    capture = io.StringIO()
    import contextlib

    with contextlib.redirect_stdout(capture):
        code = main(
            [
                "calibrate",
                "ur10",
                str(folder / "data.csv"),
                "--tool",
                "tool0",
                "--validate",
                str(folder / "valid.csv"),
                "--report",
                str(folder / "report.json"),
                "-o",
                str(folder / "cal.urdf"),
                "--html",
                str(folder / "page.html"),
            ]
        )
    assert code == 0
    return folder, capture.getvalue(), json.loads((folder / "report.json").read_text())


@pytest.mark.slow
def test_the_rows_reproduce_the_reported_figures(calibrated):
    _, _, report = calibrated
    rows = report["rows"]
    assert (
        rows["joints"]
        == [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ]
        and rows["joint_units"] == ["rad"] * 6
    )
    for section, n in (("calibration", 40), ("validation", 20)):
        part = rows[section]
        assert (
            part["n"] == n and np.shape(part["joint_values"]) == (n, 6) and len(part["point"]) == n
        )
        for stage in ("before", "after"):
            position = np.asarray(part[f"position_{stage}_m"])
            angle = np.asarray(part[f"orientation_{stage}_rad"])
            stats = report[section][stage]
            assert np.sqrt(np.mean(position**2)) == pytest.approx(stats["rms_position_m"], rel=1e-9)
            assert position.max() == pytest.approx(stats["max_position_m"], rel=1e-9)
            assert np.sqrt(np.mean(angle**2)) == pytest.approx(
                stats["rms_orientation_rad"], rel=1e-9
            )
    flagged = [i for i, f in enumerate(rows["calibration"]["outlier"]) if f]
    assert flagged == sorted(o["row"] for o in report["outliers"]) and OUTLIER_ROW in flagged
    assert "outlier" not in rows["validation"]
    assert report["report_version"] == 1 and report["data_files"]["calibration"].endswith(
        "data.csv"
    )


def _page_text(page: str) -> str:
    """What a reader sees as text: the page without its tags (inline SVG text included)."""
    return html.unescape(re.sub(r"<[^>]+>", " ", page.split('<section id="view">')[0]))


@pytest.mark.slow
def test_the_page_carries_the_printed_figures_and_the_plots(calibrated):
    folder, printed, report = calibrated
    page = (folder / "page.html").read_text()
    text = _page_text(page)
    figures = re.findall(r"(\d+\.\d{4} mm) -> (\d+\.\d{4} mm)", printed)
    assert len(figures) == 2  # calibration and validation, as printed
    for before, after in figures:
        assert before in text and after in text
    for section in ("calibration", "validation"):
        for stage in ("before", "after"):
            assert f"{report[section][stage]['rms_orientation_rad'] * 1e3:.4f} mrad" in text
    for key in (
        "residuals-by-row",
        "histograms",
        "against-joints",
        "origin-changes",
        "singular-values",
    ):
        figure = re.search(rf'<figure id="{key}">.*?</figure>', page, re.S)
        assert figure and "<svg" in figure.group(0), key
    by_row = re.search(r'<figure id="residuals-by-row">.*?</figure>', page, re.S).group(0)
    assert re.search(
        rf">\s*{OUTLIER_ROW}\s*<", by_row
    )  # the flagged row is labelled with its number
    assert "flagged outlier" in by_row
    assert 'class="view"' in page and "srcdoc=" in page  # the 3D view is embedded
    assert external_references(page) == []
    assert len(page.encode()) < 10e6


@pytest.mark.slow
def test_report_command_writes_the_same_figures_and_refuses_bad_input(calibrated, tmp_path, capsys):
    folder, printed, report = calibrated
    code, out, err = run(capsys, "report", folder / "report.json", "-o", tmp_path / "r.html")
    assert code == 0 and "5 figures" in out, err
    page = (tmp_path / "r.html").read_text()
    assert page.count("<svg") >= 5 and external_references(page) == []
    for before, after in re.findall(r"(\d+\.\d{4} mm) -> (\d+\.\d{4} mm)", printed):
        assert before in _page_text(page) and after in _page_text(page)
    original = (folder / "report.json").read_bytes()
    code, _, err = run(capsys, "report", folder / "report.json", "-o", folder / "report.json")
    assert (
        code == 1
        and len(err.strip().splitlines()) == 1
        and (folder / "report.json").read_bytes() == original
    )
    truncated = tmp_path / "truncated.json"
    truncated.write_bytes(original[: len(original) // 2])
    code, _, err = run(capsys, "report", truncated, "-o", tmp_path / "t.html")
    assert code == 1 and "truncated" in err and len(err.strip().splitlines()) == 1
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**report, "report_version": 99}))
    code, _, err = run(capsys, "report", other, "-o", tmp_path / "o.html")
    assert code == 1 and "report_version 99" in err and len(err.strip().splitlines()) == 1
    for bad in ('{"model": "x"}', "[1, 2]", "not json at all"):
        other.write_text(bad)
        code, _, err = run(capsys, "report", other, "-o", tmp_path / "o.html")
        assert code == 1 and err.startswith("modcal: error:") and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "t.html").exists() and not (tmp_path / "o.html").exists()


# -- the page in real Chromium ------------------------------------------------------------------------
class _RecordingProxy:
    """A TCP listener standing in for Chromium's proxy: every request the page makes arrives here."""

    def __init__(self):
        self.server = socket.socket()
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(16)
        self.server.settimeout(0.2)
        self.port = self.server.getsockname()[1]
        self.requests: list[bytes] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while not self.stop.is_set():
            try:
                connection, _ = self.server.accept()
            except OSError:
                continue
            with connection:
                connection.settimeout(1.0)
                try:
                    self.requests.append(connection.recv(512))
                except OSError:
                    self.requests.append(b"(no request line)")

    def close(self):
        self.stop.set()
        self.thread.join()
        self.server.close()


CHROMIUM_OWN_HOSTS = re.compile(
    rb"^(?:GET|POST|CONNECT) \S*?(?:google\.com|googleapis\.com|gvt1\.com|gstatic\.com)"
    rb"[:/]"
)


def _page_requests(page, tmp_path, width: int, height: int) -> tuple[list[bytes], bytes]:
    """The requests a page makes while headless Chromium screenshots it (Chromium's own update and
    time checks left out), and the screenshot. Every request goes to a recording proxy: the host
    resolver rule of :mod:`modcal_pin.view.chromium` is dropped, or nothing would reach it."""
    proxy = _RecordingProxy()
    png = tmp_path / f"{page.stem}.png"
    command = chromium.screenshot_command(
        chromium.find_chromium(),
        page.as_uri(),
        str(png),
        str(tmp_path / f"profile-{page.stem}"),
        width,
        height,
    )
    command = [
        f"--proxy-server=http://127.0.0.1:{proxy.port}" if c.startswith("--proxy-server=") else c
        for c in command
        if not c.startswith("--host-resolver-rules")
    ]
    try:
        subprocess.run(command, capture_output=True, timeout=120, check=False)
    finally:
        proxy.close()
    return [r for r in proxy.requests if not CHROMIUM_OWN_HOSTS.match(r)], png.read_bytes()


@needs_chromium
@pytest.mark.slow
def test_chromium_renders_the_page_without_a_network_request(calibrated, tmp_path):
    from PIL import Image

    folder, _, _ = calibrated
    probe = tmp_path / "probe.html"  # the check can fail: a page that fetches
    probe.write_text('<html><body><img src="http://example.com/x.png"></body></html>')
    requests, _ = _page_requests(probe, tmp_path, 200, 100)
    assert any(b"example.com/x.png" in r for r in requests)
    requests, png = _page_requests(folder / "page.html", tmp_path, 1200, 7000)
    assert requests == []
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    drawn = np.abs(image - 255).sum(axis=2) > 30
    assert drawn.mean() > 0.04  # text, tables and plots drawn
    blue = (
        (image[..., 2] > 120) & (image[..., 0] < 60) & (image[..., 1] > 70) & (image[..., 1] < 150)
    )
    orange = (
        (image[..., 0] > 200) & (image[..., 1] > 130) & (image[..., 1] < 190) & (image[..., 2] < 60)
    )
    assert blue.sum() > 2000 and orange.sum() > 2000  # the plots' after and before colours
    view_rows = np.flatnonzero(drawn[-2500:].mean(axis=1) > 0.02)
    assert view_rows.size > 200  # the embedded 3D view at the bottom


def test_per_point_figures_from_the_rows():
    from modcal_pin.view.report_sections import per_point_from_rows

    rng = np.random.default_rng(1)
    before, after = rng.uniform(1e-3, 5e-3, 9), rng.uniform(1e-4, 5e-4, 9)
    point = [
        "tool:1",
        "tool:2",
        "tool:1",
        "tool:3",
        "tool:2",
        "tool:1",
        "tool:3",
        "tool:3",
        "tool:1",
    ]
    report = {
        "rows": {
            "calibration": {
                "point": point,
                "position_before_m": list(before),
                "position_after_m": list(after),
            }
        }
    }
    text = per_point_from_rows(report)
    for key in ("tool:1", "tool:2", "tool:3"):
        picked = [k for k, p in enumerate(point) if p == key]
        row = re.search(
            rf"<td>{key}</td><td>(\d+)</td><td>([\d.]+) mm</td><td>([\d.]+) mm</td>", text
        )
        assert row and int(row.group(1)) == len(picked)
        assert row.group(2) == f"{np.sqrt(np.mean(before[picked] ** 2)) * 1e3:.4f}"
        assert row.group(3) == f"{np.sqrt(np.mean(after[picked] ** 2)) * 1e3:.4f}"
    report["rows"]["calibration"]["point"] = ["tool"] * 9
    assert per_point_from_rows(report) == ""  # one point: nothing to split


@pytest.mark.slow
def test_view_with_pose_and_the_report_embedded_in_the_page(calibrated, tmp_path, capsys):
    folder, printed, _ = calibrated
    view = [
        "view",
        "ur10",
        "--tool",
        "tool0",
        "--calibrated",
        folder / "cal.urdf",
        "--data",
        folder / "data.csv",
        "--registration",
        folder / "report.json",
    ]
    code, out, err = run(capsys, *view, "--pose", OUTLIER_ROW, "--html", tmp_path / "view.html")
    assert code == 0, err
    page = (tmp_path / "view.html").read_text()
    legend = html.unescape(re.search(r'<div id="modcal-legend".*?</div>', page, re.S).group(0))
    before, after = re.findall(r"(\d+\.\d{4} mm) -> (\d+\.\d{4} mm)", printed)[0]
    assert (
        f"report: calibration RMS position {before} -> {after}" in legend
    )  # as calibrate printed it
    assert f"row {OUTLIER_ROW}: residual" in legend and "99 % of pure noise" in legend
    code, out, err = run(
        capsys,
        "report",
        folder / "report.json",
        "--view",
        tmp_path / "view.html",
        "-o",
        tmp_path / "page.html",
    )
    assert code == 0 and "and the 3D view" in out, err
    assert "modcal-legend" in html.unescape((tmp_path / "page.html").read_text())
    code, _, err = run(capsys, *view, "--pose", 40, "--html", tmp_path / "bad.html")
    assert (
        code == 1
        and "pose row 40: the data have 40 rows" in err
        and len(err.strip().splitlines()) == 1
    )
    code, _, err = run(
        capsys,
        "report",
        folder / "report.json",
        "--view",
        folder / "data.csv",
        "-o",
        tmp_path / "x.html",
    )
    assert code == 1 and "not a view" in err and not (tmp_path / "x.html").exists()


@pytest.mark.slow
def test_the_page_shows_the_prior_noise_and_origin_change_sections_only_when_present(calibrated):
    from modcal_pin.view.report_page import noise_levels, report_page

    _, _, report = calibrated
    assert report["options"]["noise_m"] is None  # not stated: estimated
    estimated = report["noise"]["estimated"]
    assert noise_levels(report)["position"] == [
        ("estimated", pytest.approx(1e3 * estimated["position"]))
    ]
    page = report_page(report)
    for key in ("prior", "noise", "origin_changes"):
        assert f'<section id="{key}">' in page
    assert "(validation.per_frame)" in page
    stats = report["validation"]["per_frame"]["tool0"]
    row = re.search(
        r"\(validation\.per_frame\).*?<tr><td>tool0</td><td>20</td>"
        r"<td>([\d.]+ mm)</td><td>([\d.]+ mm)</td>",
        page,
        re.S,
    )
    assert row.groups() == tuple(
        f"{stats[s]['rms_position_m'] * 1e3:.4f} mm" for s in ("before", "after")
    )
    figure = re.search(r'<figure id="origin-changes">.*?</figure>', page, re.S).group(0)
    assert (
        "origin_changes" in figure and ">tolerance<" in figure
    )  # the URDF's change, tolerance ticks
    change = report["origin_changes"][0]
    row = re.search(rf"<tr[^>]*><td>{change['joint']}\.dx</td>(.*?)</tr>", page).group(1)
    assert f"{change['tolerance_m'] * 1e3:.4f} mm" in row  # the joint's tolerance column
    bare = {k: v for k, v in report.items() if k not in ("prior", "noise", "origin_changes")}
    page = report_page(bare)
    assert all(f'<section id="{key}">' not in page for key in ("prior", "noise", "origin_changes"))
    assert "identified twist" in re.search(
        r'<figure id="origin-changes">.*?</figure>', page, re.S
    ).group(0)


def test_residual_plot_labels_every_flagged_row_of_every_panel():
    """Several outliers in pose data (two panels a data set, two data sets): each is labelled once per panel."""
    from modcal_pin.view import plots

    rng = np.random.default_rng(3)
    flagged = np.zeros(300, bool)
    flagged[[5, 17, 123, 250, 299]] = True

    def row_set(name, outlier):
        quantities = tuple(
            plots.Quantity(label, unit, rng.uniform(1, 5, 300), rng.uniform(0.01, 0.1, 300))
            for label, unit in (("position", "mm"), ("orientation", "mrad"))
        )
        return plots.RowSet(name, quantities, rng.uniform(-1, 1, (300, 6)), outlier)

    svg = plots.residuals_by_row(
        [row_set("calibration", flagged), row_set("held-out", np.zeros(300, bool))]
    )
    for row in (5, 17, 123, 250, 299):
        assert len(re.findall(rf">\s*{row}\s*<", svg)) >= 2  # position and orientation panels
    assert svg.count("held-out: orientation residual per row") == 1
