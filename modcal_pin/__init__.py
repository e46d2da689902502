"""modcal_pin: kinematic calibration of modular reconfigurable robots and any URDF robot.

Implements Chen & Yang 1997 (local product-of-exponentials error model, 6- and 7-parameter dyads)
on Pinocchio. The main entry points:

* :func:`load_assembly`, :func:`compile_assembly`, :func:`aim_to_urdf` (AIM assemblies -> URDF)
* :func:`load_model` -> :class:`KinematicModel` (URDF file/text, example-robot-data name,
  pin.Model); ``configurations`` / ``chain_values`` convert chain-joint values to Pinocchio's q
  (size nq) and back
* :func:`error_layout`, :class:`ErrorParameters`, :func:`apply_errors` (the error layer)
* :func:`read_csv` (with :class:`CsvOptions`) / :func:`write_csv` -> :class:`MeasurementSet`;
  :func:`check_measurements` against a robot
* :func:`random_configurations`, :func:`random_errors`, :func:`simulate_measurements`
  (simulated experiments)
* :func:`identify` -> :class:`CalibrationResult` (with its :class:`Registration`);
  :func:`evaluate` on held-out data; :func:`predicted_position_std` at any configuration
* :func:`export_urdf` (the calibrated URDF)
* :func:`calibration_of` / :func:`load_calibration` (report or overlay) -> :class:`Calibration`;
  :func:`apply_calibration` puts it into your own ``pin.Model`` (e.g. ``pin.buildModelFromUrdf``)
  and its collision and visual ``pin.GeometryModel``s

Units are SI (m, rad) throughout.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names for type checkers; at run time each is imported when first used
    from .assembly.aim_files import Assembly, load_assembly
    from .assembly.compiler import CompiledAssembly, aim_to_urdf, compile_assembly
    from .engine.compliance import JointCompliances
    from .engine.error_geometry import ErrorParameters, apply_errors
    from .engine.error_model import ErrorLayout, compliance_blocks, error_layout
    from .engine.identify import Problem, evaluate, identify
    from .engine.options import IdentifyOptions
    from .engine.registration import Registration
    from .engine.result import CalibrationResult
    from .exceptions import InvalidValueError, ModcalError, UnknownNameError
    from .measurements.consistency import check_measurements
    from .measurements.measurement_files import CsvOptions, read_csv, write_csv
    from .measurements.measurement_set import MeasurementSet
    from .measurements.probe import random_configurations
    from .output.calibrated_models import apply_calibration
    from .output.calibration import Calibration, calibration_of, load_calibration
    from .output.deflection import Deflector, deflector
    from .output.export import export_urdf
    from .planning.prediction import predicted_position_std
    from .planning.simulate import random_errors, simulate_measurements
    from .robot.gravity import Payload
    from .robot.loading import load_model
    from .robot.model import KinematicModel

# each public name and the module that defines it: ``import modcal_pin`` loads none of them, so
# ``from modcal_pin import apply_calibration`` loads what applying needs and not the solver
_HOMES = {
    "Assembly": "assembly.aim_files",
    "load_assembly": "assembly.aim_files",
    "CompiledAssembly": "assembly.compiler",
    "aim_to_urdf": "assembly.compiler",
    "compile_assembly": "assembly.compiler",
    "JointCompliances": "engine.compliance",
    "ErrorLayout": "engine.error_model",
    "compliance_blocks": "engine.error_model",
    "ErrorParameters": "engine.error_geometry",
    "apply_errors": "engine.error_geometry",
    "error_layout": "engine.error_model",
    "Problem": "engine.identify",
    "evaluate": "engine.identify",
    "identify": "engine.identify",
    "IdentifyOptions": "engine.options",
    "Registration": "engine.registration",
    "CalibrationResult": "engine.result",
    "InvalidValueError": "exceptions",
    "ModcalError": "exceptions",
    "UnknownNameError": "exceptions",
    "check_measurements": "measurements.consistency",
    "CsvOptions": "measurements.measurement_files",
    "read_csv": "measurements.measurement_files",
    "write_csv": "measurements.measurement_files",
    "MeasurementSet": "measurements.measurement_set",
    "random_configurations": "measurements.probe",
    "apply_calibration": "output.calibrated_models",
    "Calibration": "output.calibration",
    "calibration_of": "output.calibration",
    "load_calibration": "output.calibration",
    "Deflector": "output.deflection",
    "deflector": "output.deflection",
    "export_urdf": "output.export",
    "predicted_position_std": "planning.prediction",
    "random_errors": "planning.simulate",
    "simulate_measurements": "planning.simulate",
    "Payload": "robot.gravity",
    "load_model": "robot.loading",
    "KinematicModel": "robot.model",
}


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'modcal_pin' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{home}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))


__version__ = "0.1.0"

__all__ = [
    "Assembly",
    "CompiledAssembly",
    "aim_to_urdf",
    "compile_assembly",
    "load_assembly",
    "Calibration",
    "apply_calibration",
    "calibration_of",
    "load_calibration",
    "CalibrationResult",
    "check_measurements",
    "Deflector",
    "deflector",
    "JointCompliances",
    "Payload",
    "compliance_blocks",
    "ErrorLayout",
    "ErrorParameters",
    "IdentifyOptions",
    "InvalidValueError",
    "KinematicModel",
    "MeasurementSet",
    "ModcalError",
    "Registration",
    "UnknownNameError",
    "apply_errors",
    "error_layout",
    "evaluate",
    "export_urdf",
    "identify",
    "Problem",
    "load_model",
    "predicted_position_std",
    "CsvOptions",
    "read_csv",
    "random_configurations",
    "random_errors",
    "simulate_measurements",
    "write_csv",
]
