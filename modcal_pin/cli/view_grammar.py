"""The grammar of ``modcal view`` and ``modcal report``: flags, help and examples."""

from __future__ import annotations

import argparse

from .arguments import (
    add_data_unit_arguments,
    add_payload_arguments,
    add_robot_arguments,
)

EPILOG_VIEW = """examples:
  modcal view ur10 --calibrated calibrated.urdf --data data.csv --png view.png --html view.html
  modcal view robot.urdf --tool tcp --configuration 0,-1.2,1.5,0,0.5,0  # live: open the URL
  modcal view ur10 --tool tool0 --calibrated cal.urdf --data data.csv --registration rep.json \
      --pose 12 --html sag.html      # a --compliance calibration: the ghost sags at row 12
"""


EPILOG_REPORT = """examples:
  modcal report report.json -o report.html          # summary, plots, parameters; opens offline
  modcal view robot.urdf --calibrated cal.urdf --data data.csv --registration report.json \\
      --html view.html
  modcal report report.json --view view.html -o report.html   # with the 3D view embedded
"""


def add_view_command(commands: argparse._SubParsersAction) -> None:
    """``modcal view``: what to draw, then how to show it."""
    view = commands.add_parser(
        "view",
        help="show nominal and calibrated robots, measurements and residuals "
        "(meshcat: live, HTML or PNG)",
        epilog=EPILOG_VIEW,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_robot_arguments(
        view, "measured frame(s) (default: the data's frames, else the robot's last frame)"
    )
    view.add_argument(
        "--calibrated", metavar="URDF", help="calibrated URDF of the same robot, drawn as a ghost"
    )
    view.add_argument(
        "--data", metavar="DATA.csv", help="measurements: drawn as points with residuals"
    )
    view.add_argument(
        "--registration",
        metavar="REPORT.json",
        help="the device frame and markers of a calibrate report, for data in a device frame",
    )
    view.add_argument(
        "--compliance-file",
        metavar="FILE",
        help="the calibrated robot's joint compliances (a compliance file or a calibrate report; "
        "default: the --registration report's, when it has them): it predicts at the joint values "
        "gravity bent, and the ghost sags, exaggerated like its geometry",
    )
    add_payload_arguments(view)
    add_data_unit_arguments(view)
    _add_drawing_arguments(view)


def _add_drawing_arguments(view: argparse.ArgumentParser) -> None:
    """Where the robots stand, how residuals and the calibration are magnified, the picture."""
    view.add_argument(
        "--configuration",
        metavar="Q1,Q2,...",
        help="chain-joint values to draw the robots at (rad or m; default: a representative "
        "data row)",
    )
    view.add_argument(
        "--pose",
        type=int,
        default=None,
        metavar="ROW",
        help="draw the robots at this 0-based data row and highlight its residual",
    )
    view.add_argument(
        "--noise-mm",
        type=float,
        default=None,
        metavar="S",
        help="position noise std per axis in mm, to colour the residuals against (default: the "
        "--registration report's, else the residuals' RMS)",
    )
    view.add_argument(
        "--magnification",
        type=float,
        default=None,
        metavar="K",
        help="residual magnification (default: automatic, reported)",
    )
    view.add_argument(
        "--exaggeration",
        type=float,
        default=None,
        metavar="K",
        help="exaggerate the calibration's change in the ghost K times "
        "(default: automatic; 1 = true scale)",
    )
    view.add_argument("--width", type=int, default=1280, help="PNG width in pixels (default 1280)")
    view.add_argument("--height", type=int, default=960, help="PNG height in pixels (default 960)")
    view.add_argument(
        "--html", metavar="FILE", help="write a self-contained HTML file (opens offline)"
    )
    view.add_argument("--png", metavar="FILE", help="render a PNG with headless Chromium")
    view.add_argument(
        "--serve-for",
        type=float,
        default=None,
        metavar="S",
        help="without --html/--png: keep the live server S seconds (default: until Ctrl-C)",
    )


def add_report_command(commands: argparse._SubParsersAction) -> None:
    rep = commands.add_parser(
        "report",
        help="a calibration report as one self-contained HTML page with plots",
        epilog=EPILOG_REPORT,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rep.add_argument(
        "report", metavar="REPORT.json", help="report written by modcal calibrate --report"
    )
    rep.add_argument(
        "-o", "--output", required=True, metavar="HTML", help="page to write (never the report)"
    )
    rep.add_argument(
        "--view",
        metavar="FILE",
        help="a view from modcal view --html or --png, embedded in the page",
    )
