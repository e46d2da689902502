"""A robot's parameterisation: local-POE error blocks on its URDF joint origins, joint compliances,
the device frame and the marker offsets (:mod:`modcal_pin.engine.error_model`,
:mod:`modcal_pin.engine.compliance`, :mod:`modcal_pin.engine.residuals`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MeasurementSet
from ..robot.gravity import Payload
from ..robot.model import KinematicModel
from .compliance import Deflection
from .error_geometry import ErrorGeometry
from .error_model import ErrorLayout
from .parameterisation import State
from .priors import InformationPrior
from .registration import Observed, Registration, initial_registration
from .residuals import Linearization, Linearizer

if TYPE_CHECKING:
    from .options import IdentifyOptions


class OnErrorGeometry:
    """A parameterisation whose blocks are those of an :class:`ErrorGeometry` (``geometry``): its
    nominal, parameter values and models come from it."""

    geometry: ErrorGeometry

    @property
    def nominal_transforms(self) -> np.ndarray:
        return self.geometry.nominal_transforms

    def parameters(self, T: np.ndarray, off: np.ndarray) -> np.ndarray:
        return self.geometry.parameters(T, off).values

    def build(self, T: np.ndarray, off: np.ndarray, rigid: bool) -> KinematicModel:
        return self.geometry.build(T, off, rigid=rigid)


class RobotParameterisation(OnErrorGeometry):
    """One robot and one data set: ``layout`` holds the robot's blocks (geometry, then
    compliances), then the registration's (a ``base`` block for an unknown device frame, a
    ``marker`` block per unknown marker); ``payload``: what the measured frame carries (the rows'
    ``payload_kg`` masses, when the data have them, replace its mass)."""

    known: InformationPrior | None = None  # a robot's prior is its tolerances alone

    def __init__(
        self,
        model: KinematicModel,
        data: MeasurementSet,
        layout: ErrorLayout,
        options: IdentifyOptions,
        measure: str,
        payload: Payload | None = None,
    ):
        self.layout = layout
        self.geometry = ErrorGeometry(model, layout)
        deflection = None
        if any(b.kind == "compliance" for b in layout.blocks):
            values = data_values(model, data)
            deflection = Deflection(model, layout, values, payload, data.payload_kg)
        self.deflection, self.payload = deflection, payload
        self.linearizer = Linearizer(
            self.geometry, data, measure, options.frame, options.jacobian, deflection
        )
        lin = self.linearizer
        self.k, self.rows, self.keys, self.point_index = lin.k, lin.rows, lin.keys, lin.point_index
        self.position_sigma = data.position_sigma
        self.data, self.measure = data, measure
        # pose rows: the rotation rows of the Jacobian follow from its translation rows
        self.rotation_rows = self.geometry.rotation_rows() if lin.k == 6 else None
        local_adjoint = (options.frame, options.jacobian) == ("local", "adjoint")
        self.aligned = lin.aligned_view() if lin.k == 6 and local_adjoint else None
        blocks = layout.blocks
        self.base_block = next((k for k, b in enumerate(blocks) if b.kind == "base"), None)
        self.marker_blocks = {b.name: k for k, b in enumerate(blocks) if b.kind == "marker"}

    @property
    def parameter_torques(self) -> np.ndarray:
        """Per parameter, the torque [N m or N] over which one unit of it is the solver's unit:
        a compliance's RMS gravity torque, 1 for every other parameter."""
        out = np.ones(self.layout.size)
        if self.deflection is not None:
            starts = [self.layout.slices[k].start for k in self.deflection.blocks]
            out[starts] = self.deflection.reference_torques()
        return out

    def registration(self, T: np.ndarray) -> Registration:
        """The device frame and marker offsets of the point ``T`` (identity where known)."""
        keys = self.linearizer.keys
        markers = [
            T[self.marker_blocks[key]] if key in self.marker_blocks else np.eye(4) for key in keys
        ]
        base = np.eye(4) if self.base_block is None else T[self.base_block]
        return Registration(base, keys, np.array(markers))

    def evaluate(self, model: KinematicModel, T: np.ndarray, off: np.ndarray) -> Linearization:
        return self.linearizer.evaluate(model, off, self.registration(T), with_jacobian=False)

    def jacobian(self, state: State, rows: slice, out: np.ndarray) -> np.ndarray:
        registration = self.registration(state.T)
        return self.linearizer.jacobian(
            state.model, state.offsets, registration, rows, out, state.linearization.poses
        )

    def aligned_jacobian(self, state: State, rows: slice, out: np.ndarray) -> np.ndarray:
        """:meth:`jacobian` aligned with the device frame (:meth:`Linearizer.aligned_view`; the
        Jacobian of :meth:`aligned_residuals`)."""
        assert self.aligned is not None
        registration = self.registration(state.T)
        return self.aligned.jacobian(
            state.model, state.offsets, registration, rows, out, state.linearization.poses
        )

    def aligned_residuals(self, state: State) -> np.ndarray:
        assert self.aligned is not None
        return self.aligned.aligned_residuals(state.linearization)

    def registered(self, T: np.ndarray, lin: Linearization) -> np.ndarray:
        data, rotations = self.data, self.data.rotations if self.measure == "pose" else None
        observed = Observed(data.positions, rotations, self.keys, self.point_index)
        start = initial_registration(
            lin.predicted,
            observed,
            base=self.base_block is not None,
            markers=bool(self.marker_blocks),
        )
        T = T.copy()
        if self.base_block is not None:
            T[self.base_block] = start.base
        for key, k in self.marker_blocks.items():
            T[k] = start.marker(key)
        return T
