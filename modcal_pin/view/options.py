"""What a view is asked to show (:class:`ViewOptions`) and what it showed (:class:`ViewInfo`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidValueError
from ..registration import Registration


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
    ``model.joints``), None for a representative one; ``magnification``: residual scale factor,
    None to pick one so the longest residual is about a tenth of the robot's size;
    ``exaggeration``: factor on the calibration's change of every joint and frame placement when
    drawing the ghost (1 = true scale), None to pick one so the ghost moves visibly (about 8 % of
    the robot's size) when the calibration changed it less. ``registration``: the device frame and
    markers the data were measured through (a calibration's ``registration``); the points are then
    drawn in the robot's root frame and compared with the predicted markers."""

    configuration: tuple[float, ...] | None = None
    ghost_color: tuple[float, float, float] = (1.0, 0.55, 0.0)
    ghost_opacity: float = 0.35
    magnification: float | None = None
    exaggeration: float | None = None
    width: int = 1280
    height: int = 960
    background: tuple[float, float, float] = (1.0, 1.0, 1.0)
    grid: bool = True
    registration: Registration | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        if self.configuration is not None:
            values = np.asarray(self.configuration, dtype=float).reshape(-1) \
                if _is_numeric(self.configuration) else None
            if values is None or not np.all(np.isfinite(values)):
                raise InvalidValueError(f"configuration {self.configuration!r}; give finite joint values "
                                        "(rad or m), one per chain joint")
            set_(self, "configuration", tuple(float(v) for v in values))
        if self.registration is not None and not isinstance(self.registration, Registration):
            raise InvalidValueError(f"registration is a {type(self.registration).__name__}; give a Registration "
                                    "(a calibration's result.registration)")
        set_(self, "ghost_color", _rgb("ghost colour", self.ghost_color))
        set_(self, "background", _rgb("background colour", self.background))
        if not (_is_number(self.ghost_opacity) and 0.0 < self.ghost_opacity <= 1.0):
            raise InvalidValueError(f"ghost opacity {self.ghost_opacity!r}; it must be a number in (0, 1]")
        if self.magnification is not None and not (_is_number(self.magnification) and self.magnification > 0):
            raise InvalidValueError(f"residual magnification {self.magnification!r}; it must be a number > 0 "
                                    "or None (automatic)")
        if self.exaggeration is not None and not (_is_number(self.exaggeration) and self.exaggeration >= 1):
            raise InvalidValueError(f"ghost exaggeration {self.exaggeration!r}; it must be a number >= 1 "
                                    "or None (automatic)")
        if not isinstance(self.grid, (bool, np.bool_)):
            raise InvalidValueError(f"grid {self.grid!r}; it must be True or False")
        for name in ("width", "height"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and 16 <= value <= 8192):
                raise InvalidValueError(f"image {name} {value!r}; it must be an integer from 16 to 8192 pixels")
            set_(self, name, int(value))


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.number)) and not isinstance(value, bool) and math.isfinite(value)


def _is_numeric(value) -> bool:
    try:
        np.asarray(value, dtype=float)
        return not isinstance(value, (str, bytes))
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True)
class ViewInfo:
    """What was drawn. ``configuration_source``: "given", "data" (the row closest to the median) or
    "zero"; ``geometry``: "urdf" (the URDF visuals) or "skeleton" (no visuals); ``missing_meshes``:
    mesh URIs that could not be found (those visuals are left out); camera in world coordinates [m]."""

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
