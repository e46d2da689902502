"""Loading a KinematicModel: from a URDF file or text, an example-robot-data name, or a
pin.Model."""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pinocchio as pin

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from .chains import names_hint
from .locking import lock_joints
from .model import KinematicModel
from .packages import default_package_dirs
from .urdf_checks import check_urdf, mimic_joints, urdfdom_messages

log = logging.getLogger(__name__)

# the measured frames: names, one comma-separated string, or None (the model's last frame)
Frames = Iterable[str] | str | None
# joints held at a value for good: {joint: values} or (joint, values) pairs
Lock = Mapping[str, Iterable[float]] | Iterable[tuple[str, Iterable[float]]] | None


def _as_names(frames: Frames, model: pin.Model | None = None) -> tuple[str, ...]:
    """Frame names from a list or a comma-separated string; None means the model's last frame."""
    if frames is None and model is not None and len(model.frames) > 1:
        return (model.frames[len(model.frames) - 1].name,)
    if isinstance(frames, str):
        return tuple(f for f in (s.strip() for s in frames.split(",")) if f)
    return tuple(frames or ())


def load_model(
    source: str | os.PathLike | pin.Model,
    frames: Frames,
    package_dirs: Iterable[str] | None = None,
    lock: Lock = None,
) -> KinematicModel:
    """Load a robot from a URDF file path, URDF text, an example-robot-data name, or a
    ``pin.Model``.

    ``frames``: the measured frame name(s) (a list, or one string with commas; None: the model's
    last frame, usually its tool, for when nothing is measured, e.g. to view a robot). A string
    that is an existing file is read as URDF; one starting with ``<`` is URDF text; any other
    string must be an example-robot-data robot name (e.g. ``ur10``, ``panda``,
    ``tiago_no_hand``). ``lock`` {joint: values} holds joints at a value for good
    (:mod:`modcal_pin.robot.locking`).
    """
    if isinstance(source, pin.Model):
        return from_pinocchio(source, frames, lock)
    if isinstance(source, os.PathLike) or (
        isinstance(source, str) and not source.lstrip().startswith("<")
    ):
        path = Path(source)
        if path.is_file() and path.suffix.lower() == ".xacro":
            raise ModcalError(
                f"{str(source)!r} is a xacro file: expand it with "
                "modcal_pin.ros.xacro_input.load_xacro(path, frames, {name: value}) (the modcal "
                "command line does so itself)"
            )
        if path.is_file():
            return from_urdf_file(path, frames, package_dirs, lock)
        if isinstance(source, str) and os.sep not in source and not path.suffix:
            return from_example_robot_data(source, frames, lock)
        raise ModcalError(
            f"robot file {str(source)!r} does not exist (give a URDF file, URDF text, "
            "or an example-robot-data name such as 'ur10')"
        )
    if isinstance(source, str):
        return from_urdf_text(source, frames, package_dirs=package_dirs, lock=lock)
    raise InvalidValueError(
        f"cannot load a robot from a {type(source).__name__}; give a path, URDF text, "
        "an example-robot-data name or a pin.Model"
    )


def from_urdf_text(
    text: str,
    frames: Frames,
    package_dirs: Iterable[str] | None = None,
    source: str | None = None,
    lock: Lock = None,
) -> KinematicModel:
    """Build from URDF text (fixed base; fixed joints are merged by Pinocchio; ``lock`` as in
    :func:`load_model`)."""
    check_urdf(text, source)
    try:
        with urdfdom_messages() as printed:
            model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as err:
        why = "; ".join(
            line.removeprefix("Error:").strip()
            for line in printed
            if not line.startswith("at line")
        )
        raise InvalidValueError(
            f"not a valid URDF{f' ({source})' if source else ''}: {why or err}"
        ) from None
    for line in printed:
        log.debug("urdfdom: %s", line)
    dirs = tuple(package_dirs) if package_dirs else default_package_dirs(None)
    urdf = _Urdf(text, source, tuple(dirs), mimic_joints(text, source))
    return _kinematic_model(model, frames, lock, urdf)


@dataclass(frozen=True)
class _Urdf:
    """The URDF a model was built from: its text, its file (None for text), the package folders
    of its meshes and its ``<mimic>`` joints (as :attr:`KinematicModel.mimic`)."""

    text: str
    source: str | None
    package_dirs: tuple[str, ...]
    mimic: tuple[tuple[str, str, float, float], ...]


def _kinematic_model(
    model: pin.Model, frames: Frames, lock: Lock, urdf: _Urdf | None = None
) -> KinematicModel:
    """The KinematicModel of a Pinocchio model (built from ``urdf``, None for none) with the joints
    of ``lock`` locked ({joint: values}, or (joint, values) pairs as
    :attr:`KinematicModel.locked`)."""
    name = model.name or "robot"
    held = {joint: tuple(float(v) for v in values) for joint, values in dict(lock or {}).items()}
    if held:
        model = lock_joints(model, held, urdf.source if urdf else None)
    return KinematicModel(
        name,
        _as_names(frames, model),
        urdf.text if urdf else None,
        urdf.source if urdf else None,
        urdf.package_dirs if urdf else (),
        model,
        locked=tuple(held.items()),
        mimic=urdf.mimic if urdf else (),
    )


def from_urdf_file(
    path: str | os.PathLike,
    frames: Frames,
    package_dirs: Iterable[str] | None = None,
    lock: Lock = None,
) -> KinematicModel:
    """Build from a URDF file (its mesh packages looked for beside it unless ``package_dirs``)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read URDF file {str(path)!r}: {err}") from None
    try:
        return from_urdf_text(
            text, frames, package_dirs or default_package_dirs(path), source=str(path), lock=lock
        )
    except ModcalError as err:
        if "xmlns:xacro" in text or "${" in text:  # a xacro file by another name
            raise type(err)(
                f"{err} ({str(path)!r} looks like xacro: name it .xacro, or expand it first)"
            ) from None
        raise


def example_robot_data_urdf(name: str) -> tuple[Path, tuple[str, ...]]:
    """Path of the URDF of an example-robot-data robot and its package folders."""
    from example_robot_data.robots_loader import ROBOTS
    from example_robot_data.utils import getModelPath

    loader = ROBOTS.get(name)
    if loader is None or not loader.urdf_filename:
        known = sorted(k for k, v in ROBOTS.items() if v.urdf_filename)
        raise UnknownNameError(
            f"unknown example-robot-data robot {name!r}; known: {names_hint(known, 80)}"
        )
    subpath = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    model_dir = Path(getModelPath(subpath)).resolve()
    return model_dir / subpath, (str(model_dir.parent.parent), str(model_dir))


def from_example_robot_data(name: str, frames: Frames, lock: Lock = None) -> KinematicModel:
    """Load an example-robot-data robot by name, fixed base, from its URDF (e.g. ``ur10``,
    ``panda``)."""
    path, package_dirs = example_robot_data_urdf(name)
    model = from_urdf_file(path, frames, package_dirs, lock)
    return dataclasses.replace(model, name=name)


def from_pinocchio(model: pin.Model, frames: Frames, lock: Lock = None) -> KinematicModel:
    """Wrap a copy of a ``pin.Model`` (no URDF: it can be calibrated, not exported)."""
    return _kinematic_model(model.copy(), frames, lock)
