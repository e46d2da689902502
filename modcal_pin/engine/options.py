"""The settings of an identification, shared by robots and kits, with the defaults the CLI uses."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..exceptions import InvalidValueError
from .defaults import DEFAULT_MAX_STD
from .objective import LOSSES
from .priors import Tolerances
from .residuals import FRAMES, JACOBIANS

DAMPINGS = ("none", "lm")
SUBSPACES = ("current", "start")
START_NOISE_M = 1e-4  # where an estimated noise level starts [m per axis]
START_NOISE_RAD = 1e-3  # [rad per axis]


@dataclass(frozen=True)
class IdentifyOptions:
    """Solver settings. Noise levels weight the residuals (standard deviations: ``noise_m`` per
    position axis [m], ``noise_rad`` per rotation axis [rad]); None (the default) estimates that
    noise from the residuals, per measured point (:mod:`modcal_pin.engine.variance_components`),
    starting from :data:`START_NOISE_M` / :data:`START_NOISE_RAD`; ``step_tol`` bounds the step norm
    in the ``length_unit_m`` metric; ``rank_rtol`` is the singular-value threshold relative to the
    largest. ``update`` "rigid" composes steps with Exp, "first_order" with the paper's I + hat(x).
    ``jacobian`` "adjoint" (the paper's eq. 30 on forward kinematics of all rows at once) or
    "regressor" (Pinocchio's frame kinematic regressor, row by row: the same Jacobian, slower).
    ``loss`` "huber", "soft_l1" or "cauchy" down-weights rows beyond ``loss_scale`` robust standard
    deviations of the residuals (:mod:`modcal_pin.engine.objective`); ``damping`` "lm" adds
    Levenberg-Marquardt damping to the subspace step. ``subspace`` "current" re-evaluates the
    identifiable subspace at every iteration's point; "start" keeps the one of the starting point
    (the paper's first-order iterations need it: their non-rigid models are not a point to
    re-evaluate at). ``max_std``: a direction the data determine no better than this standard
    deviation (in the solver metric: m or rad, at the residuals' own noise level) is left
    unidentified, at its nominal value; 0 keeps every numerically identifiable direction.
    ``tolerances``: the robot's tolerances (:mod:`modcal_pin.engine.priors`), which judge the
    corrections and, with ``prior`` (the default), are a Gaussian prior at the nominal;
    ``prior=False`` is plain least squares."""

    noise_m: float | None = None
    noise_rad: float | None = None
    max_iterations: int = 50
    step_tol: float = 1e-10
    cost_rtol: float = 1e-12
    rank_rtol: float = 1e-9
    length_unit_m: float = 1.0
    update: str = "rigid"
    frame: str = "local"
    jacobian: str = "adjoint"
    damping: str = "none"
    loss: str = "linear"
    loss_scale: float = 3.0
    subspace: str = "current"
    max_std: float = DEFAULT_MAX_STD
    tolerances: Tolerances = Tolerances()
    prior: bool = True

    def __post_init__(self) -> None:
        if not (
            isinstance(self.max_std, (int, float))
            and np.isfinite(self.max_std)
            and self.max_std >= 0
        ):
            raise InvalidValueError(
                f"max_std = {self.max_std!r}; it must be a number >= 0 (0: no limit)"
            )
        for name in ("noise_m", "noise_rad", "length_unit_m", "loss_scale"):
            value = getattr(self, name)
            if value is None and name.startswith("noise"):
                continue
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise InvalidValueError(f"{name} = {value!r}; it must be a positive number")
        for name in ("step_tol", "cost_rtol", "rank_rtol"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value < 1):
                raise InvalidValueError(f"{name} = {value!r}; it must be in [0, 1)")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise InvalidValueError(
                f"max_iterations = {self.max_iterations!r}; it must be an integer >= 1"
            )
        for name, allowed in (
            ("update", ("rigid", "first_order")),
            ("frame", FRAMES),
            ("jacobian", JACOBIANS),
            ("damping", DAMPINGS),
            ("loss", LOSSES),
            ("subspace", SUBSPACES),
        ):
            if getattr(self, name) not in allowed:
                raise InvalidValueError(f"{name} = {getattr(self, name)!r}; allowed: {allowed}")
        if not isinstance(self.tolerances, Tolerances):
            raise InvalidValueError(
                f"tolerances = {self.tolerances!r}; give a modcal_pin.Tolerances value"
            )
        if self.update == "first_order" and self.jacobian != "adjoint":
            raise InvalidValueError(
                "first-order updates make non-rigid models; they need jacobian='adjoint'"
            )

    @property
    def weighting_noise(self) -> tuple[float, float]:
        """(m, rad): the noise levels that weight the residuals at the start (the given ones, else
        the starting values of the estimation)."""
        return (
            START_NOISE_M if self.noise_m is None else self.noise_m,
            START_NOISE_RAD if self.noise_rad is None else self.noise_rad,
        )

    @classmethod
    def paper(cls, **changes: Any) -> IdentifyOptions:
        """The paper's setting: mm and rad weighed alike, first-order updates, base-frame eq. 30,
        stop at ||x|| < 1e-5 (mm, rad), the subspace of the starting point, structural rank only."""
        base = cls(
            noise_m=1e-3,
            noise_rad=1.0,
            length_unit_m=1e-3,
            update="first_order",
            frame="world",
            jacobian="adjoint",
            step_tol=1e-5,
            cost_rtol=0.0,
            subspace="start",
            max_std=0.0,
            prior=False,
        )
        return replace(base, **changes)
