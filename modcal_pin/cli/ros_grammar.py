"""The grammar of the ROS outputs: calibrate's ``--ur-kinematics`` / ``--xacro-overlay`` /
``--keep-structure`` flags and ``modcal export`` (docs/ros.md)."""

from __future__ import annotations

import argparse

EPILOG_EXPORT = """examples:
  modcal export ur5e.urdf report.json --format ur-kinematics -o my_robot_calibration.yaml
  modcal export ur.urdf.xacro ur_type:=ur10e overlay.yaml --format ur-kinematics \\
      --ur-kinematics-in factory.yaml -o k.yaml
  modcal export robot.urdf.xacro report.json --format xacro-overlay -o origins.yaml

Then: ros2 launch ur_robot_driver ur_control.launch.py ur_type:=ur5e robot_ip:=... \\
        kinematics_params_file:=$PWD/my_robot_calibration.yaml   (docs/ros.md)
"""


def add_export_command(commands: argparse._SubParsersAction) -> None:
    export = commands.add_parser(
        "export",
        help="write a calibration (report or overlay) as a UR kinematics file or a xacro overlay",
        epilog=EPILOG_EXPORT,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    export.add_argument(
        "robot",
        metavar="ROBOT",
        help="the nominal robot the calibration was made for: URDF or xacro "
        "file (name:=value arguments anywhere on the line)",
    )
    export.add_argument(
        "--package-dir",
        action="append",
        default=None,
        metavar="DIR",
        help="folder to resolve package:// URIs and $(find PKG) in (repeatable)",
    )
    export.add_argument(
        "calibration",
        metavar="CALIBRATION",
        nargs="?",
        default=None,
        help="a calibrate --report JSON, --overlay YAML or --xacro-overlay YAML (default: none, "
        "the "
        "nominal robot's own origins, e.g. to start a xacro's origins file)",
    )
    export.add_argument(
        "--format",
        choices=("ur-kinematics", "xacro-overlay"),
        required=True,
        help="ur-kinematics: ur_description's kinematics_params; xacro-overlay: every joint's "
        "origin",
    )
    export.add_argument(
        "--ur-kinematics-in",
        metavar="YAML",
        help="the robot's factory kinematics file: its hash is carried over",
    )
    export.add_argument("-o", "--output", required=True, metavar="YAML", help="file to write")


def add_ros_output_arguments(parser: argparse.ArgumentParser) -> None:
    """calibrate's ROS outputs (docs/ros.md)."""
    parser.add_argument(
        "--ur-kinematics",
        metavar="YAML",
        help="write the calibration as a UR kinematics_params file (ROBOT: a ur_description URDF)",
    )
    parser.add_argument(
        "--ur-kinematics-in",
        metavar="YAML",
        help="the robot's factory kinematics file: its hash is carried into --ur-kinematics",
    )
    parser.add_argument(
        "--xacro-overlay",
        metavar="YAML",
        help="write every joint's origin {xyz, rpy} for a xacro to read with xacro.load_yaml",
    )
    parser.add_argument(
        "--keep-structure",
        action="store_true",
        help="hold the nominal parallel / intersecting / "
        "perpendicular joint axes (closed-form IK); says what it costs, on --validate data too",
    )
