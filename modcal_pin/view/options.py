"""What a view is asked to show (:class:`ViewOptions`) and what it showed (:class:`ViewInfo`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..engine.compliance import JointCompliances
from ..engine.registration import Registration
from ..exceptions import InvalidValueError
from ..robot.gravity import Payload
from .marks import GHOST_RGB


def _rgb(name: str, value) -> tuple[float, float, float]:
    try:
        rgb = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        rgb = ()
    if len(rgb) != 3 or not all(0.0 <= v <= 1.0 for v in rgb):
        raise InvalidValueError(f"{name} {value!r}; give three numbers (r, g, b) from 0 to 1")
    return rgb


@dataclass(frozen=True)
class ViewOptions:
    """How the view is drawn. ``configuration``: chain-joint values (rad or m, in the order of
    ``model.joints``), None for a representative one; ``magnification``: residual scale factor, None
    to pick one so the longest residual is about a tenth of the robot's size; ``exaggeration``:
    factor on the calibration's change of every joint and frame placement when drawing the ghost (1
    = true scale), None to pick one so the ghost moves visibly (about 8 % of the robot's size) when
    the calibration changed it less. ``registration``: the device frame and markers the data were
    measured through (a calibration's ``registration``); the points are then drawn in the robot's
    root frame and compared with the predicted markers. ``pose_row``: draw the robots at this
    0-based data row and highlight its residual (instead of ``configuration``); ``noise_m``: the
    per-axis position noise sigma [m] the residuals are coloured against (None: their RMS);
    ``legend``: write the legend (colours, factors, scale, RMS and ``caption`` lines) in the picture
    of the HTML page and the PNG. ``compliance``: the calibrated robot's joint compliances (a
    calibration's ``compliance``, :class:`~modcal_pin.engine.compliance.JointCompliances`); its
    predictions are then made at the joint values gravity bent the readings to, and the ghost sags
    at the configuration drawn, the sag exaggerated by the ghost's factor; ``payload``: the load
    of the compliant joints (rows with a ``payload_kg`` carry their own mass), None for none."""

    configuration: tuple[float, ...] | None = None
    ghost_color: tuple[float, float, float] = GHOST_RGB
    ghost_opacity: float = 1.0
    magnification: float | None = None
    exaggeration: float | None = None
    width: int = 1280
    height: int = 960
    background: tuple[float, float, float] = (1.0, 1.0, 1.0)
    grid: bool = True
    registration: Registration | None = None
    pose_row: int | None = None
    noise_m: float | None = None
    legend: bool = True
    caption: tuple[str, ...] = ()
    compliance: JointCompliances | None = None
    payload: Payload | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        self._check_marks()
        self._check_compliance()
        if self.configuration is not None:
            values = (
                np.asarray(self.configuration, dtype=float).reshape(-1)
                if _is_numeric(self.configuration)
                else None
            )
            if values is None or not np.all(np.isfinite(values)):
                raise InvalidValueError(
                    f"configuration {self.configuration!r}; give finite joint values "
                    "(rad or m), one per chain joint"
                )
            set_(self, "configuration", tuple(float(v) for v in values))
        if self.registration is not None and not isinstance(self.registration, Registration):
            raise InvalidValueError(
                f"registration is a {type(self.registration).__name__}; give a Registration "
                "(a calibration's result.registration.fitted)"
            )
        set_(self, "ghost_color", _rgb("ghost colour", self.ghost_color))
        set_(self, "background", _rgb("background colour", self.background))
        if not (_is_number(self.ghost_opacity) and 0.0 < self.ghost_opacity <= 1.0):
            raise InvalidValueError(
                f"ghost opacity {self.ghost_opacity!r}; it must be a number in (0, 1]"
            )
        if self.magnification is not None and not (
            _is_number(self.magnification) and self.magnification > 0
        ):
            raise InvalidValueError(
                f"residual magnification {self.magnification!r}; it must be a number > 0 "
                "or None (automatic)"
            )
        if self.exaggeration is not None and not (
            _is_number(self.exaggeration) and self.exaggeration >= 1
        ):
            raise InvalidValueError(
                f"ghost exaggeration {self.exaggeration!r}; it must be a number >= 1 "
                "or None (automatic)"
            )
        if not isinstance(self.grid, (bool, np.bool_)):
            raise InvalidValueError(f"grid {self.grid!r}; it must be True or False")
        for name in ("width", "height"):
            value = getattr(self, name)
            if not (
                isinstance(value, (int, np.integer))
                and not isinstance(value, bool)
                and 16 <= value <= 8192
            ):
                raise InvalidValueError(
                    f"image {name} {value!r}; it must be an integer from 16 to 8192 pixels"
                )
            set_(self, name, int(value))

    def _check_marks(self) -> None:
        """The options of what the view marks: the row drawn, the noise, the legend and its
        caption."""
        row = self.pose_row
        if row is not None and not (
            isinstance(row, (int, np.integer)) and not isinstance(row, bool) and row >= 0
        ):
            raise InvalidValueError(
                f"pose row {row!r}; give a 0-based data row number (an integer >= 0)"
            )
        if row is not None and self.configuration is not None:
            raise InvalidValueError(
                "give a configuration or a pose row to draw the robots at, not both"
            )
        if self.noise_m is not None and not (_is_number(self.noise_m) and self.noise_m > 0):
            raise InvalidValueError(
                f"noise {self.noise_m!r}; it must be a position sigma > 0 in m, or None"
            )
        if not isinstance(self.legend, (bool, np.bool_)):
            raise InvalidValueError(f"legend {self.legend!r}; it must be True or False")
        if isinstance(self.caption, str) or not all(isinstance(line, str) for line in self.caption):
            raise InvalidValueError(f"caption {self.caption!r}; give a tuple of text lines")
        object.__setattr__(self, "caption", tuple(self.caption))

    def _check_compliance(self) -> None:
        """The compliances and the payload that loads them."""
        if self.compliance is not None and not isinstance(self.compliance, JointCompliances):
            raise InvalidValueError(
                f"compliance is a {type(self.compliance).__name__}; give JointCompliances (a "
                "calibration's compliance, modcal_pin.load_calibration(...).compliance) or None"
            )
        if self.payload is not None and not isinstance(self.payload, Payload):
            raise InvalidValueError(
                f"payload is a {type(self.payload).__name__}; give a Payload(mass_kg, com_m) "
                "or None"
            )
        if self.payload is not None and self.compliance is None:
            raise InvalidValueError(
                "a payload loads the compliant joints; give the calibration's compliance too"
            )


def _is_number(value) -> bool:
    return (
        isinstance(value, (int, float, np.number))
        and not isinstance(value, bool)
        and math.isfinite(value)
    )


def _is_numeric(value) -> bool:
    try:
        np.asarray(value, dtype=float)
        return not isinstance(value, (str, bytes))
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True)
class JointDeflection:
    """A compliant joint's deflection ``value`` under gravity (``-c tau``, true scale) in
    ``unit`` ("rad", or "m" for a prismatic joint)."""

    joint: str
    value: float
    unit: str


@dataclass(frozen=True)
class ViewInfo:
    """What was drawn. ``configuration_source``: "given", "data" (the row closest to the median) or
    "zero" or "data row"; ``geometry``: "urdf" (the URDF visuals) or "skeleton" (no visuals);
    ``missing_meshes``: mesh URIs that could not be found (``stand_ins`` parts are drawn instead);
    camera in world coordinates [m]. ``rms_nominal_m`` / ``rms_calibrated_m``: RMS length of the
    residuals drawn, from the nominal / calibrated robot (through the registration given);
    ``residual_counts``: residuals within ``residual_bound_m``, within 3 bounds, beyond (the bound
    from the "noise" or the "RMS"); ``pose_residual_m``: that of ``pose_row``; ``scale_m``: the
    floor grid's square and the scale bar's length. With compliances: ``deflection``, each
    compliant joint's sag at the configuration drawn (true scale), and ``ghost_configuration``,
    the joint values the ghost is drawn at (the configuration plus ``exaggeration`` times the
    sag)."""

    joints: tuple[str, ...]
    configuration: tuple[float, ...]
    configuration_source: str
    ghost: bool
    geometry: str
    n_points: int
    magnification: float
    exaggeration: float
    max_residual_m: float | None
    camera_position: tuple[float, ...]
    camera_target: tuple[float, ...]
    missing_meshes: tuple[str, ...] = ()
    html_path: str | None = None
    png_path: str | None = None
    rms_nominal_m: float | None = None
    rms_calibrated_m: float | None = None
    residual_bound_m: float | None = None
    residual_bound_basis: str = ""
    residual_counts: tuple[int, ...] = ()
    pose_row: int | None = None
    pose_residual_m: float | None = None
    scale_m: float | None = None
    stand_ins: int = 0
    deflection: tuple[JointDeflection, ...] = ()
    ghost_configuration: tuple[float, ...] | None = None
