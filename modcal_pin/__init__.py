"""modcal_pin: kinematic calibration of modular reconfigurable robots and any URDF robot.

Implements Chen & Yang 1997 (local product-of-exponentials error model, 6- and 7-parameter dyads)
on Pinocchio. The main entry points:

* :func:`load_assembly`, :func:`compile_assembly`, :func:`aim_to_urdf` (AIM assemblies -> URDF)
* :func:`load_model` -> :class:`KinematicModel` (URDF file/text, example-robot-data name, pin.Model)
* :func:`error_layout`, :class:`ErrorParameters`, :func:`apply_errors` (the error layer)
* :func:`read_csv` / :func:`write_csv` -> :class:`MeasurementSet`; :mod:`modcal_pin.simulate`
* :func:`identify` -> :class:`CalibrationResult`; :func:`evaluate` on held-out data
* :func:`export_urdf` (the calibrated URDF)

Units are SI (m, rad) throughout.
"""

from .assembly.aim_files import Assembly, load_assembly
from .assembly.compiler import CompiledAssembly, aim_to_urdf, compile_assembly
from .error_model import ErrorLayout, ErrorParameters, apply_errors, error_layout
from .exceptions import InvalidValueError, ModcalError, UnknownNameError
from .export import export_urdf
from .identify import CalibrationResult, IdentifyOptions, evaluate, identify
from .measurement_files import read_csv, write_csv
from .measurements import MeasurementSet
from .model import KinematicModel, load_model

__version__ = "0.1.0"

__all__ = [
    "Assembly", "CompiledAssembly", "aim_to_urdf", "compile_assembly", "load_assembly",
    "CalibrationResult", "ErrorLayout", "ErrorParameters", "IdentifyOptions", "InvalidValueError",
    "KinematicModel", "MeasurementSet", "ModcalError", "UnknownNameError", "apply_errors", "error_layout",
    "evaluate", "export_urdf", "identify", "load_model", "read_csv", "write_csv",
]
