"""The calibrated robot's sag under gravity in the view, for a calibration with joint compliances.

The calibrated URDF is the unloaded geometry: it predicts a measurement at the joint values gravity
bent the readings to, ``q - c tau(q)``, not at the readings. So the view predicts from the bent
values, and the ghost stands where gravity bends it at the configuration drawn, the sag exaggerated
by the ghost's factor like its geometric change. Torques come from the nominal robot's URDF
inertias (as in the fit), with the payload given or, at a data row of data with a ``payload_kg``
column, that row's mass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..measurements.measurement_set import MeasurementSet
from ..robot.model import KinematicModel
from .options import JointDeflection, ViewOptions


@dataclass(frozen=True, eq=False)
class Sag:
    """``bent`` (N, J): the data rows' chain-joint values where gravity bent them [rad, m] (None
    without data); ``deflection`` (J,): the sag ``-c tau`` at the configuration drawn, true scale,
    zero on the joints that do not bend; ``deflections``: the compliant joints' sag with units."""

    bent: np.ndarray | None
    deflection: np.ndarray
    deflections: tuple[JointDeflection, ...]

    def ghost_values(self, values: np.ndarray, factor: float) -> np.ndarray:
        """The joint values (J,) the ghost is drawn at: ``values`` plus ``factor`` times the
        sag."""
        return np.asarray(values, dtype=float) + factor * self.deflection


def gravity_sag(
    nominal: KinematicModel,
    data: MeasurementSet | None,
    readings: np.ndarray | None,
    values: np.ndarray,
    row: int | None,
    options: ViewOptions,
) -> Sag | None:
    """The sag of ``options.compliance`` (None without): the data's ``readings`` (N, J) bent, and
    the deflection at the drawn ``values`` (J,), data row ``row`` (its payload mass) or None."""
    compliance = options.compliance
    if compliance is None:
        return None
    masses = None if data is None else data.payload_kg
    bent = (
        None
        if readings is None
        else compliance.deflected(nominal, readings, options.payload, masses)
    )
    row_mass = None if masses is None or row is None else np.asarray(masses)[row : row + 1]
    drawn = compliance.deflected(nominal, np.asarray(values)[None], options.payload, row_mass)[0]
    deflection = drawn - values
    deflections = tuple(
        JointDeflection(joint, float(deflection[k]), "m" if kind == "prismatic" else "rad")
        for k, (joint, kind) in enumerate(zip(nominal.joints, nominal.joint_kinds))
        if joint in compliance.values
    )
    return Sag(bent, deflection, deflections)
