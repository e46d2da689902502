"""Tolerances as a Gaussian prior on the robot's error parameters (maximum a posteriori fitting).

A tolerance is the standard deviation of each component of a joint origin's error before any
measurement: ``tolerance_m`` for its translations (and a prismatic joint's offset),
``tolerance_rad`` for its rotations (and a revolute joint's offset). The prior is centred on the
nominal robot; it enters the least squares as one extra row per robot parameter, ``p_i / tol_i``, so
a direction the data barely see stays near the nominal instead of following the noise, while a
direction the data determine well is not moved by it. Registration parameters (device frame,
markers) get none.

Per joint (or per module) tolerances come as rules: shell-style patterns over URDF joint names,
the first matching rule giving a joint its values (:class:`Tolerances`, :func:`read_tolerances`).
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from .defaults import DEFAULT_TOLERANCE_M, DEFAULT_TOLERANCE_RAD
from .error_model import ErrorLayout


def _positive(value, what: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not np.isfinite(value)
        or value <= 0
    ):
        raise InvalidValueError(f"{what} = {value!r}; a tolerance must be a finite number > 0")
    return float(value)


@dataclass(frozen=True)
class ToleranceRule:
    """Joints whose URDF name matches ``pattern`` (shell-style: ``arm_*``) get these tolerances
    (None: the default's)."""

    pattern: str
    tolerance_m: float | None = None
    tolerance_rad: float | None = None


@dataclass(frozen=True)
class Tolerances:
    """Prior standard deviations per error component [m, rad]: the default, and rules by joint name
    (the first rule whose pattern matches a joint decides)."""

    tolerance_m: float = DEFAULT_TOLERANCE_M
    tolerance_rad: float = DEFAULT_TOLERANCE_RAD
    rules: tuple[ToleranceRule, ...] = ()

    def __post_init__(self) -> None:
        _positive(self.tolerance_m, "tolerance_m")
        _positive(self.tolerance_rad, "tolerance_rad")
        for rule in self.rules:
            for name in ("tolerance_m", "tolerance_rad"):
                if getattr(rule, name) is not None:
                    _positive(getattr(rule, name), f"{rule.pattern!r}: {name}")

    def of_joint(self, joint: str) -> tuple[float, float]:
        """(tolerance_m, tolerance_rad) of a URDF joint."""
        for rule in self.rules:
            if fnmatch.fnmatchcase(joint, rule.pattern):
                return (
                    rule.tolerance_m or self.tolerance_m,
                    rule.tolerance_rad or self.tolerance_rad,
                )
        return self.tolerance_m, self.tolerance_rad

    def check_patterns(self, layout: ErrorLayout) -> None:
        """Every rule must match a calibrated joint: a pattern matching none is a typo."""
        joints = [b.name for b in layout.blocks if not b.is_registration]
        for rule in self.rules:
            if not fnmatch.filter(joints, rule.pattern):
                raise UnknownNameError(
                    f"tolerance pattern {rule.pattern!r} matches none of the calibrated joints "
                    f"({', '.join(joints[:6])}{', ...' if len(joints) > 6 else ''})"
                )

    def std(self, layout: ErrorLayout) -> np.ndarray:
        """The prior standard deviation of every parameter of ``layout`` [m or rad]; inf (no prior)
        for the registration's and the compliances (only the data say how a joint bends)."""
        out = np.full(layout.size, np.inf)
        for b, sl in zip(layout.blocks, layout.slices):
            if b.is_geometry:
                metres, radians = self.of_joint(b.name)
                out[sl] = np.where(b.is_length, metres, radians)
        return out

    def as_dict(self) -> dict:
        return {
            "tolerance_m": self.tolerance_m,
            "tolerance_rad": self.tolerance_rad,
            "rules": [
                {
                    "pattern": r.pattern,
                    "tolerance_m": r.tolerance_m,
                    "tolerance_rad": r.tolerance_rad,
                }
                for r in self.rules
            ],
        }


def _rule_values(entry, where: str) -> tuple[float | None, float | None]:
    """(m, rad) of a ``{mm: T, mrad: R}`` mapping; either may be left out."""
    if not isinstance(entry, dict) or not entry or set(entry) - {"mm", "mrad"}:
        raise InvalidValueError(
            f"{where}: give a mapping with 'mm' and/or 'mrad', e.g. {{mm: 1, mrad: 2}}; "
            f"got {entry!r}"
        )
    metres = _positive(entry["mm"], f"{where}: mm") * 1e-3 if "mm" in entry else None
    radians = _positive(entry["mrad"], f"{where}: mrad") * 1e-3 if "mrad" in entry else None
    return metres, radians


def tolerances_from_mapping(
    document: object, default: Tolerances | None = None, where: str = "tolerances"
) -> Tolerances:
    """Tolerances from ``{default: {mm, mrad}, joints: {PATTERN: {mm, mrad}, ...}}`` (mm, mrad),
    over ``default`` (the built-in tolerances when None)."""
    base = default or Tolerances()
    if not isinstance(document, dict) or set(document) - {"default", "joints"}:
        raise InvalidValueError(
            f"{where}: expected a mapping with keys 'default' and/or 'joints'; got "
            f"{sorted(document) if isinstance(document, dict) else type(document).__name__}"
        )
    metres, radians = base.tolerance_m, base.tolerance_rad
    if "default" in document:
        m, r = _rule_values(document["default"], f"{where}: default")
        metres, radians = m or metres, r or radians
    joints = document.get("joints") or {}
    if not isinstance(joints, dict):
        raise InvalidValueError(f"{where}: 'joints' must map joint-name patterns to {{mm, mrad}}")
    rules = tuple(
        ToleranceRule(str(p), *_rule_values(v, f"{where}: joints: {p}")) for p, v in joints.items()
    )
    return Tolerances(metres, radians, rules + base.rules)


def read_tolerances(path: str | Path, default: Tolerances | None = None) -> Tolerances:
    """A tolerances YAML file (:func:`tolerances_from_mapping`)."""
    import yaml  # here, not with the module: identify() needs no YAML (12 ms of its import)

    from ..yaml_files import load_yaml, yaml_problem

    try:
        text = Path(path).read_text()
    except OSError as err:
        raise ModcalError(
            f"cannot read the tolerances file {str(path)!r}: {err.strerror or err}"
        ) from None
    try:
        document = load_yaml(text)
    except yaml.YAMLError as err:
        raise InvalidValueError(f"{path}: not valid YAML ({yaml_problem(err)})") from None
    return tolerances_from_mapping(document, default, str(path))


@dataclass(frozen=True, eq=False, repr=False)
class InformationPrior:
    """What an earlier fit knew of some parameters: their ``columns`` in the layout, the square
    root ``L`` (r, len(columns)) of their information (``L^T L = C^-1``) and their values
    ``centre`` (SI). It replaces the tolerances on those columns (a kit's earlier campaign)."""

    columns: np.ndarray
    L: np.ndarray
    centre: np.ndarray


class Prior:
    """The prior's rows of the least-squares problem on one layout: residuals ``-p / tol`` (and,
    with an :class:`InformationPrior`, ``L (centre - p)`` on its columns) and their Jacobian with
    respect to a right-composed step, in the solver's scaled metric."""

    def __init__(
        self,
        layout: ErrorLayout,
        std: np.ndarray,
        scale: np.ndarray,
        known: InformationPrior | None = None,
    ):
        self.layout, self.scale, self.known = layout, scale, known
        std = std.copy()
        if known is not None:
            std[known.columns] = np.inf
        self.rows = np.flatnonzero(np.isfinite(std))
        self.inverse_std = 1.0 / std[self.rows]

    def cost(self, values: np.ndarray) -> float:
        """The prior's share of the cost at parameter values (layout order, SI)."""
        cost = float(np.sum((values[self.rows] * self.inverse_std) ** 2))
        if self.known is not None:
            cost += float(
                np.sum((self.known.L @ (self.known.centre - values[self.known.columns])) ** 2)
            )
        return cost

    def equations(
        self, values: np.ndarray, relative_transforms: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(A, y): the prior's rows ``A dz ~ y``. ``relative_transforms`` (nb, 4, 4) are the blocks'
        ``T0^-1 T``, whose log's derivative (``Jlog6``) maps a composed step to the parameters."""
        D = self._derivative(relative_transforms) * self.scale[None, :]
        A, y = D[self.rows] * self.inverse_std[:, None], -values[self.rows] * self.inverse_std
        if self.known is not None:
            A_known, y_known = self._known_rows(values, D)
            A, y = np.vstack([A, A_known]), np.concatenate([y, y_known])
        return A, y

    def known_equations(
        self, values: np.ndarray, relative_transforms: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """(A, y): the rows of what an earlier fit knew alone (None without an
        :class:`InformationPrior`): they identify directions as data do."""
        if self.known is None:
            return None
        return self._known_rows(values, self._derivative(relative_transforms) * self.scale[None, :])

    def _known_rows(self, values: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        known = self.known
        assert known is not None
        return known.L @ D[known.columns], known.L @ (known.centre - values[known.columns])

    def _derivative(self, relative_transforms: np.ndarray) -> np.ndarray:
        """d(parameters) / d(step) (n, n), block diagonal; zero on the registration."""
        n = self.layout.size
        D = np.zeros((n, n))
        for k, (b, sl) in enumerate(zip(self.layout.blocks, self.layout.slices)):
            if b.is_registration:
                continue
            if b.is_scalar:  # a joint offset or a compliance alone: added, not composed
                D[sl.start, sl.start] = 1.0
                continue
            J = np.asarray(pin.Jlog6(pin.SE3(relative_transforms[k])))
            start = sl.start
            twist = J[:3, :3] if b.translation_only else J
            size = twist.shape[0]
            D[start : start + size, start : start + size] = twist
            if b.offset:
                D[sl.stop - 1, sl.stop - 1] = 1.0
        return D
