"""What the solver needs of a calibration problem: its parameters and what they predict.

The solver (:mod:`modcal_pin.engine.solver`) iterates on block transforms ``T`` (nb, 4, 4) and joint
offsets ``off`` (nb,), one per block of an :class:`ErrorLayout` whose registration blocks come last.
What the blocks mean is the parameterisation's business: for a robot they are errors on its URDF
joint origins (:class:`~modcal_pin.engine.robot_parameterisation.RobotParameterisation`); for a kit,
errors of module and connector instances shared by several assemblies, each with its own
registration (:class:`~modcal_pin.kit.parameterisation.KitParameterisation`). Everything else
(weights, robust losses, priors, the identifiable subspace, the step rule, noise estimation and the
covariance) is the solver's and the same for both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..robot.spatial import error_transform
from .error_model import ErrorLayout
from .priors import InformationPrior
from .reduction import Reduced
from .residuals import Linearization


@dataclass(eq=False, repr=False)
class State:
    """A point of the solver: block transforms ``T`` (nb, 4, 4), joint ``offsets`` (nb,), what
    they predict with (``model``: a robot's calibrated model, or a kit) and its residuals and
    predictions (``linearization``)."""

    T: np.ndarray
    offsets: np.ndarray
    model: Any
    linearization: Linearization
    cost: float = np.inf
    problem: Reduced | None = (
        None  # the reduced problem here, for the robust scale ``problem_scale``
    )
    problem_scale: float | None = None
    values: np.ndarray | None = None  # the parameter values here (layout order, SI), once asked


class Parameterisation(Protocol):
    """Parameters -> predictions of the measured rows, their residuals and Jacobians.

    Residuals are ``(N, k)`` (k = 6 for poses, 3 for positions) in the measured frame's local
    axes (poses) or the device frame's (positions), SI; a Jacobian ``(len(rows), k, n)`` maps a
    step ``dx`` (right-composed on each block: ``T_b Exp(dx_b)``, offsets added) to the change
    of the prediction (:mod:`modcal_pin.engine.residuals`)."""

    layout: ErrorLayout
    k: int  # residual components per row
    rows: int  # measurement rows
    keys: tuple[str, ...]  # the measured points' names (noise groups, markers)
    point_index: np.ndarray  # (N,) per row: its measured point in ``keys``
    position_sigma: np.ndarray | None  # (N,) per-row position std [m], or None
    known: InformationPrior | None  # what an earlier fit knew of some parameters, or None

    @property
    def nominal_transforms(self) -> np.ndarray:
        """(nb, 4, 4): the block transforms of the nominal (the start and the prior's centre)."""
        ...

    def parameters(self, T: np.ndarray, off: np.ndarray) -> np.ndarray:
        """The parameter values (layout order, SI) of the point ``T``, ``off``."""
        ...

    def build(self, T: np.ndarray, off: np.ndarray, rigid: bool) -> Any:
        """What the point predicts with: a robot's calibrated model, a kit (``rigid``: composed
        with Exp, not the paper's first-order form)."""
        ...

    def evaluate(self, model: Any, T: np.ndarray, off: np.ndarray) -> Linearization:
        """Residuals and predictions at the point ``T``, ``off`` built as ``model`` (no
        Jacobian)."""
        ...

    def jacobian(self, state: State, rows: slice, out: np.ndarray) -> np.ndarray:
        """The Jacobian of ``rows`` at ``state``: (len(rows), c, n), the transposed view of ``out``
        (n, c, len(rows)), zeros on entry; c = 3 asks only the translation rows."""
        ...

    def registered(self, T: np.ndarray, lin: Linearization) -> np.ndarray:
        """``T`` with its registration blocks at the closed-form registration of the data against
        the predictions of ``lin``."""
        ...


@runtime_checkable
class AlignedPoseRows(Protocol):
    """A parameterisation of pose rows whose Jacobian's rotation rows are its translation rows
    times ``rotation_rows`` (n, n) (None: not so), and which can align its rows with the device
    frame (``aligned`` not None): :meth:`aligned_jacobian` is the Jacobian of
    :meth:`aligned_residuals`, each row's rotated by its prediction's rotation."""

    rotation_rows: np.ndarray | None
    aligned: Any

    def aligned_jacobian(self, state: State, rows: slice, out: np.ndarray) -> np.ndarray: ...

    def aligned_residuals(self, state: State) -> np.ndarray: ...


def composed(
    T: np.ndarray, off: np.ndarray, dx: np.ndarray, layout: ErrorLayout, first_order: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Block transforms and offsets after a step ``dx`` (layout order, SI):
    ``T_b <- T_b Exp(dx_b)`` (the paper's ``I + hat(dx_b)`` when ``first_order``),
    ``dq_b += ddq_b``."""
    T_new = T.copy()
    off_new = off.copy()
    for k, (b, sl) in enumerate(zip(layout.blocks, layout.slices)):
        step = b.twist(dx[sl])
        if np.any(step):
            T_new[k] = T[k] @ error_transform(step, first_order)
        if b.offset:
            off_new[k] = off[k] + dx[sl][-1]
    return T_new, off_new
