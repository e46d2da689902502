"""How far each calibrated joint origin moved from the nominal, how sure that is, and whether it is
plausible.

A joint's change is what the URDF's ``<origin>`` shows: the distance its ``xyz`` moved [m] and
the angle its rotation turned [rad]. Their standard deviations come from the covariance of the
block's parameters to first order (the change is the block's twist plus its joint offset along
the axis, ``xi + s dq``), projected on the direction of the change. A change beyond
its tolerance by more than :data:`PLAUSIBLE_STD` standard deviations is implausible: the data say
with confidence that the joint is farther from its drawing than its tolerance allows.

Each change also says how its rotation is written: the URDF's rpy is the exact triple nearest the
nominal's (:func:`~modcal_pin.output.export.origin_rpy`); where even that lies more than
:data:`RPY_FAR_RAD` from the nominal's (a small turn that gimbal lock cannot express near the
nominal triple), ``rpy_far`` says so and the quaternion is given.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..engine.contact_fit import ContactResult
from ..engine.error_geometry import ErrorGeometry
from ..engine.error_model import ErrorBlock, ErrorLayout
from ..engine.identify import CalibrationResult
from ..engine.priors import Tolerances
from ..engine.result import RobotFit
from ..robot.spatial import log6, relative
from .export import RPY_FAR_RAD, calibrated_origins, origin_rpy

PLAUSIBLE_STD = 3.0


@dataclass(frozen=True)
class OriginChange:
    """One joint origin's change: translation [m] and rotation [rad], their standard deviations,
    the joint's tolerances (per component) and whether the change is beyond them."""

    joint: str
    translation_m: float
    rotation_rad: float
    translation_std_m: float
    rotation_std_rad: float
    tolerance_m: float
    tolerance_rad: float
    rpy: tuple[float, ...] = (0.0, 0.0, 0.0)
    rpy_distance_rad: float = 0.0
    quaternion: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)  # qx, qy, qz, qw

    @property
    def implausible(self) -> bool:
        return bool(
            self.translation_m > self.tolerance_m + PLAUSIBLE_STD * self.translation_std_m
            or self.rotation_rad > self.tolerance_rad + PLAUSIBLE_STD * self.rotation_std_rad
        )

    def as_dict(self) -> dict:
        return {
            "joint": self.joint,
            "translation_m": self.translation_m,
            "rotation_rad": self.rotation_rad,
            "translation_std_m": self.translation_std_m,
            "rotation_std_rad": self.rotation_std_rad,
            "tolerance_m": self.tolerance_m,
            "tolerance_rad": self.tolerance_rad,
            "beyond_tolerance": self.implausible,
            "rpy": list(self.rpy),
            "rpy_distance_rad": self.rpy_distance_rad,
            "rpy_far": self.rpy_distance_rad > RPY_FAR_RAD,
            "quaternion": list(self.quaternion),
        }


def _norm_std(vector: np.ndarray, covariance: np.ndarray) -> float:
    """Standard deviation of ``|vector|`` to first order (along the vector; its spread when
    zero)."""
    norm = float(np.linalg.norm(vector))
    if norm == 0.0:
        return float(np.sqrt(max(np.trace(covariance), 0.0)))
    u = vector / norm
    return float(np.sqrt(max(u @ covariance @ u, 0.0)))


def origin_changes(result: CalibrationResult) -> tuple[OriginChange, ...]:
    """Every calibrated joint origin's change, the largest translation first (rigid
    calibrations)."""
    statistics = result.statistics
    covariance = _block_covariance(statistics.full_layout, statistics.covariance)
    return joint_origin_changes(result.fit, covariance, result.options.tolerances)


def _block_covariance(
    full: ErrorLayout, covariance: np.ndarray
) -> Callable[[ErrorBlock], np.ndarray]:
    """The covariance of one block's parameters, cut from a fit's ``covariance`` over ``full``."""
    columns = {(b.kind, b.name): sl for b, sl in zip(full.blocks, full.slices)}

    def of(block: ErrorBlock) -> np.ndarray:
        sl = columns[(block.kind, block.name)]
        return np.asarray(covariance)[sl, sl]

    return of


def joint_origin_changes(
    fit: RobotFit,
    block_covariance: Callable[[ErrorBlock], np.ndarray],
    tolerances: Tolerances,
) -> tuple[OriginChange, ...]:
    """Every joint origin ``fit`` calibrated, its change with the std ``block_covariance`` (the
    covariance of one block's parameters, SI) gives and the joint's ``tolerances``; the largest
    translation first."""
    model, layout = fit.nominal, fit.layout
    geometry = ErrorGeometry(model, layout)
    old = calibrated_origins(model, model, layout)
    new = calibrated_origins(model, fit.calibrated, layout)
    written = origin_rpy(model, fit.calibrated, layout)
    out = []
    for k, block in enumerate(layout.blocks):
        if block.name not in new or not block.is_geometry:
            continue
        before, after = old[block.name], new[block.name]
        moved = before[:3, :3].T @ (
            after[:3, 3] - before[:3, 3]
        )  # the xyz change, in the joint's frame
        turned = log6(relative(before, after))[3:]
        covariance = block_covariance(block)
        J = np.eye(6, covariance.shape[0])
        if block.offset:
            J[:, 6] = geometry.block_twists[k]
        C = J @ covariance @ J.T
        tol_m, tol_rad = tolerances.of_joint(block.name)
        rpy = written[block.name]
        out.append(
            OriginChange(
                block.name,
                float(np.linalg.norm(moved)),
                float(np.linalg.norm(turned)),
                _norm_std(moved, C[:3, :3]),
                _norm_std(turned, C[3:, 3:]),
                tol_m,
                tol_rad,
                tuple(float(v) for v in rpy.rpy),
                float(rpy.distance_rad),
                tuple(float(v) for v in rpy.quaternion),
            )
        )
    return tuple(sorted(out, key=lambda c: -c.translation_m))


def implausible_warning(changes: tuple[OriginChange, ...]) -> str | None:
    """A warning naming the joints whose change is beyond their tolerance (None when there are
    none)."""
    beyond = [c for c in changes if c.implausible]
    if not beyond:
        return None
    named = ", ".join(
        f"{c.joint} ({c.translation_m * 1e3:.3g} +- {c.translation_std_m * 1e3:.2g} mm, "
        f"{c.rotation_rad * 1e3:.3g} +- {c.rotation_std_rad * 1e3:.2g} mrad)"
        for c in beyond[:5]
    )
    return (
        f"{len(beyond)} joint origin(s) moved beyond their tolerance by more than "
        f"{PLAUSIBLE_STD:g} std: {named}; check the tolerances, or the robot and the data "
        "(the report's 'origin_changes')"
    )


def contact_origin_changes(
    result: ContactResult, tolerances: Tolerances
) -> tuple[OriginChange, ...]:
    """:func:`joint_origin_changes` of a contact calibration, from its covariance as a tracker
    calibration's."""
    covariance = _block_covariance(result.full_layout, result.covariance)
    return joint_origin_changes(result.fit, covariance, tolerances)
