"""A calibration put into the user's own Pinocchio models: the ``pin.Model`` and, with it, the
visual and collision ``pin.GeometryModel``s built from the same nominal URDF.

Pinocchio stores a geometry object's placement in its parent *joint's* frame. A link merged
through fixed joints therefore carries the fixed joints' origins inside its geometry placements
(``parentFrame`` names the link's frame): when a calibration moves such a fixed joint, each
geometry object on a moved frame keeps its placement relative to that frame. Geometry on a moved
movable joint needs nothing: the joint's own frame moves. This module imports what applying needs
(the error geometry, the loaders), never the solver.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, overload

import numpy as np
import pinocchio as pin

from ..engine.error_geometry import ErrorGeometry
from ..engine.error_model import ErrorBlock, ErrorLayout
from ..exceptions import InvalidValueError, UnknownNameError
from ..robot.loading import from_pinocchio
from ..robot.model import KinematicModel
from .calibration import Calibration, as_calibration, joint_hint

__all__ = ["apply_calibration"]

ROOT_FRAME = (
    "modcal_calibration_root"  # helper frame added to a copy while applying (never in the result)
)


@overload
def apply_calibration(
    pin_model: pin.Model,
    calibration: Calibration | str | os.PathLike,
    geometry_models: None = None,
) -> pin.Model: ...


@overload
def apply_calibration(
    pin_model: pin.Model,
    calibration: Calibration | str | os.PathLike,
    geometry_models: Sequence[pin.GeometryModel],
) -> tuple[Any, ...]: ...


def apply_calibration(
    pin_model: pin.Model,
    calibration: Calibration | str | os.PathLike,
    geometry_models: Sequence[pin.GeometryModel] | None = None,
) -> pin.Model | tuple[Any, ...]:
    """A new ``pin.Model`` (``pin_model`` is left untouched) whose URDF joints named in the
    calibration have its local origins: the model of the calibrated URDF, from the user's own model
    of the nominal one (``pin.buildModelFromUrdf``, fixed or floating base). ``calibration`` is a
    :class:`Calibration` or the path of a report or overlay (:func:`load_calibration`).

    Pinocchio merges fixed joints into joint placements and frames; they are split back so each
    origin moves exactly what editing the URDF would move, and the inertia of each link merged
    through a moved fixed joint moves with it. Names, limits and everything else are kept; an
    unknown joint name is an :class:`UnknownNameError`.

    With ``geometry_models`` (e.g. the collision and visual models of ``pin.buildModelsFromUrdf``)
    the result is ``(model, *moved)``: new geometry models in the order given, placed as the
    calibrated URDF would place them (the given ones are left untouched)."""
    if not isinstance(pin_model, pin.Model):
        raise InvalidValueError(
            f"apply_calibration needs a pinocchio.Model; got a {type(pin_model).__name__}"
        )
    calibration = as_calibration(calibration, "apply_calibration")
    geometries = _checked_geometry_models(pin_model, geometry_models)
    out = _calibrated_model(pin_model, calibration)
    if geometry_models is None:
        return out
    return (out, *(_moved_geometry(pin_model, out, g) for g in geometries))


def _calibrated_model(pin_model: pin.Model, calibration: Calibration) -> pin.Model:
    """The copy of ``pin_model`` with the calibrated joint placements, frames and inertias."""
    if not calibration.origins:
        return pin_model.copy()
    # a frame on the universe to measure: the model then has no chain joints to check, and the error
    # geometry its root, whatever the model's root joint
    work = pin_model.copy()
    root = ROOT_FRAME
    while work.existFrame(root):
        root += "_"
    work.addFrame(pin.Frame(root, 0, 0, pin.SE3.Identity(), pin.FrameType.BODY), False)
    model = from_pinocchio(work, [root])
    layout = ErrorLayout(tuple(_block(model, name, pin_model) for name in calibration.origins))
    transforms = np.array([calibration.origins[b.name] for b in layout.blocks])
    built = (
        ErrorGeometry(model, layout)
        .build(transforms, np.zeros(len(layout.blocks)))
        .pinocchio_model()
    )
    out = pin_model.copy()
    for j in range(out.njoints):
        out.jointPlacements[j] = built.jointPlacements[j]
    for f in range(len(pin_model.frames)):
        old, new = pin_model.frames[f].placement, built.frames[f].placement
        if np.array_equal(old.homogeneous, new.homogeneous):
            continue
        out.frames[f].placement = new
        # a link merged through a fixed joint: its inertia, in its frame, moves with the frame
        inertia = pin_model.frames[f].inertia
        if inertia.mass != 0.0 or np.any(inertia.inertia != 0.0):
            j = pin_model.frames[f].parentJoint
            moved = (
                out.inertias[j].toDynamicParameters()
                + new.act(inertia).toDynamicParameters()
                - old.act(inertia).toDynamicParameters()
            )
            out.inertias[j] = pin.Inertia.FromDynamicParameters(moved)
    return out


def _checked_geometry_models(
    pin_model: pin.Model, geometry_models: Sequence[pin.GeometryModel] | None
) -> list[pin.GeometryModel]:
    """The geometry models as a list, each object checked to hang on a joint and frame of
    ``pin_model`` (a geometry model built for another robot is an error naming the object)."""
    if geometry_models is None:
        return []
    if isinstance(geometry_models, pin.GeometryModel) or not isinstance(geometry_models, Sequence):
        raise InvalidValueError(
            "geometry_models must be a sequence of pinocchio.GeometryModel, e.g. "
            f"(collision, visual); got a {type(geometry_models).__name__}"
        )
    for k, geometry in enumerate(geometry_models):
        if not isinstance(geometry, pin.GeometryModel):
            raise InvalidValueError(
                f"geometry_models[{k}] must be a pinocchio.GeometryModel; got a "
                f"{type(geometry).__name__}"
            )
        for g in geometry.geometryObjects:
            frame_joint = (
                pin_model.frames[g.parentFrame].parentJoint
                if g.parentFrame < len(pin_model.frames)
                else g.parentJoint
            )
            if g.parentJoint >= pin_model.njoints or frame_joint != g.parentJoint:
                raise InvalidValueError(
                    f"geometry object {g.name!r} of geometry_models[{k}] does not hang on a "
                    f"joint and frame of the model {pin_model.name or '(unnamed)'!r}; build the "
                    "geometry models from the same URDF and model (pin.buildModelsFromUrdf)"
                )
    return list(geometry_models)


def _moved_geometry(
    nominal: pin.Model, calibrated: pin.Model, geometry: pin.GeometryModel
) -> pin.GeometryModel:
    """A copy of ``geometry`` whose objects keep their placement relative to their parent frame
    (Pinocchio stores it relative to the parent joint, through the frames' placements)."""
    out = geometry.copy()
    for g in out.geometryObjects:
        if g.parentFrame >= len(nominal.frames):
            continue  # no frame named: the object hangs on its joint's own frame
        old = nominal.frames[g.parentFrame].placement
        new = calibrated.frames[g.parentFrame].placement
        if not np.array_equal(old.homogeneous, new.homogeneous):
            g.placement = new * old.inverse() * g.placement
    return out


def _block(model: KinematicModel, name: str, pin_model: pin.Model) -> ErrorBlock:
    s = model.structure
    if s.frame(name, "joint") is not None:
        return ErrorBlock("joint", name)
    if s.frame(name, "fixed_joint") is not None:
        return ErrorBlock("fixed", name)
    known = [
        f.name
        for f in pin_model.frames
        if f.type in (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT) and f.name != "universe"
    ]
    raise UnknownNameError(
        f"calibrated joint {name!r} is not a joint of the Pinocchio model "
        f"{pin_model.name or '(unnamed)'!r} (build it from the nominal URDF the calibration was "
        f"made for); its joints: {joint_hint(known)}"
    )
