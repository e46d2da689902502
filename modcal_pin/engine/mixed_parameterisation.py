"""Tracker rows and contact rows of one robot in one problem: the robot's blocks are shared, each
part keeps its own unknowns (the tracker's device frame and markers; the touching tip, the planes
and the points), and each kind of row is weighted by its own noise.

The rows are the tracker's first, then the contacts', each with the tracker's ``k`` residual
components (a contact row's beyond its three carry zero weight). The parts are a
:class:`~modcal_pin.engine.robot_parameterisation.RobotParameterisation` and a
:class:`~modcal_pin.engine.contact_parameterisation.ContactParameterisation` on the same robot
layout; this one maps the solver's blocks to theirs.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidValueError
from ..robot.model import KinematicModel
from .contact_parameterisation import ContactParameterisation
from .error_geometry import ErrorGeometry
from .error_model import ErrorLayout
from .noise_groups import NoiseGroup, noise_groups
from .objective import residual_weights
from .parameterisation import State
from .priors import InformationPrior
from .residuals import Linearization
from .robot_parameterisation import OnErrorGeometry, RobotParameterisation


class MixedParameterisation(OnErrorGeometry):
    """``tracker`` rows, then ``contacts`` rows, of one robot (``robot``: its layout, the blocks
    both parts start with)."""

    known: InformationPrior | None = None
    position_sigma: np.ndarray | None = None
    judged_registration = True  # the contacts' tip and planes are judged (a tracker's frame too)

    def __init__(
        self,
        model: KinematicModel,
        robot: ErrorLayout,
        tracker: RobotParameterisation,
        contacts: ContactParameterisation,
    ):
        if robot.is_compliance.any():
            raise InvalidValueError("compliance is not fitted with contacts yet; drop --compliance")
        self.tracker, self.contacts = tracker, contacts
        shared = len(robot.blocks)
        tracker_own, contact_own = tracker.layout.blocks[shared:], contacts.layout.blocks[shared:]
        self.layout = ErrorLayout(robot.blocks + tracker_own + contact_own)
        self.geometry = ErrorGeometry(model, self.layout)
        nt = len(tracker_own)
        self._tracker_blocks = np.r_[np.arange(shared), shared + np.arange(nt)]
        self._contact_blocks = np.r_[np.arange(shared), shared + nt + np.arange(len(contact_own))]
        self._tracker_columns = _columns(self.layout, self._tracker_blocks)
        self._contact_columns = _columns(self.layout, self._contact_blocks)
        self.k, self.split = tracker.k, tracker.rows
        self.rows = tracker.rows + contacts.rows
        self.keys = tracker.keys + contacts.keys
        self.point_index = np.r_[tracker.point_index, contacts.point_index + len(tracker.keys)]

    def parts(self, T: np.ndarray, off: np.ndarray) -> tuple[tuple, tuple]:
        """(T, offsets) of the tracker part and of the contact part at the point ``T``, ``off``."""
        t, c = self._tracker_blocks, self._contact_blocks
        return (T[t], off[t]), (T[c], off[c])

    def evaluate(self, model: KinematicModel, T: np.ndarray, off: np.ndarray) -> Linearization:
        """Both parts' residuals, stacked; ``poses`` holds the parts' linearizations."""
        (Tt, ot), (Tc, oc) = self.parts(T, off)
        tracked = self.tracker.evaluate(model, Tt, ot)
        touched = self.contacts.evaluate(model, Tc, oc)
        residuals = np.zeros((self.rows, self.k))
        residuals[: self.split] = tracked.residuals
        residuals[self.split :, :3] = touched.residuals
        predicted = np.concatenate([tracked.predicted, touched.predicted])
        return Linearization(residuals, None, predicted, (tracked, touched))

    def jacobian(self, state: State, rows: slice, out: np.ndarray) -> np.ndarray:
        """The Jacobian (len(rows), c, n), the transposed view of ``out`` (n, c, len)."""
        tracked, touched = state.linearization.poses
        (Tt, ot), (Tc, oc) = self.parts(state.T, state.offsets)
        c, start, stop = out.shape[1], rows.start, rows.stop
        if start < self.split:
            part = slice(start, min(stop, self.split))
            width = part.stop - part.start
            sub = np.zeros((len(self._tracker_columns), c, width))
            self.tracker.jacobian(State(Tt, ot, state.model, tracked), part, sub)
            out[self._tracker_columns, :, :width] = sub
        if stop > self.split:
            part = slice(max(start, self.split) - self.split, stop - self.split)
            width, first = part.stop - part.start, max(start, self.split) - start
            sub = np.zeros((len(self._contact_columns), 3, width))
            self.contacts.jacobian(State(Tc, oc, state.model, touched), part, sub)
            kept = min(c, 3)
            out[self._contact_columns, :kept, first : first + width] = sub[:, :kept]
        return out.transpose(2, 1, 0)

    def registered(self, T: np.ndarray, lin: Linearization) -> np.ndarray:
        """Each part's own unknowns at their closed forms (the robot's blocks untouched)."""
        tracked, touched = lin.poses
        (Tt, _), (Tc, _) = self.parts(T, np.zeros(len(T)))
        T = T.copy()
        T[self._tracker_blocks] = self.tracker.registered(Tt, tracked)
        T[self._contact_blocks] = self.contacts.registered(Tc, touched)
        return T

    def residual_weights(self, noise_m: float, noise_rad: float) -> np.ndarray:
        """The tracker's weights on its rows, the contacts' (zero beyond three) on theirs."""
        w = np.zeros((self.rows, self.k))
        tracker = self.tracker
        w[: self.split] = residual_weights(
            tracker.position_sigma, tracker.rows, self.k, noise_m, noise_rad
        )
        w[self.split :, :3] = self.contacts.residual_weights(noise_m, noise_rad)
        return w

    def noise_groups(self, position: bool, orientation: bool) -> tuple[NoiseGroup, ...]:
        """The tracker's groups (per measured point) and each contact kind's."""
        tracker = self.tracker
        own = noise_groups(tracker.point_index, tracker.keys, self.k, position, orientation)
        touched = tuple(
            NoiseGroup(g.kind, g.key, g.rows + self.split, g.components)
            for g in self.contacts.noise_groups(position, orientation)
        )
        return own + touched


def _columns(layout: ErrorLayout, blocks: np.ndarray) -> np.ndarray:
    """The parameter columns of ``layout``'s ``blocks``, in order."""
    return np.concatenate(
        [np.arange(layout.slices[b].start, layout.slices[b].stop) for b in blocks]
    )
