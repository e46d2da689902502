"""The calibrated robot's uncertainty where it was not measured: predicted position standard
deviations."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..engine.compliance import Deflection
from ..engine.error_geometry import ErrorGeometry
from ..engine.error_model import ErrorLayout
from ..engine.identify import CalibrationResult
from ..engine.registration import Registration
from ..engine.residuals import Linearization, Linearizer
from ..exceptions import ModcalError
from ..measurements.probe import probe_set

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


def predicted_position_std(
    result: CalibrationResult,
    values: ArrayLike,
    frame: str | None = None,
    marker: str | None = None,
) -> np.ndarray:
    """Standard deviation (N, 3) [m] per device-frame axis of the calibrated prediction of a
    measured point at chain-joint ``values`` (N, J), from the parameter covariance. ``frame``
    defaults to the only measured frame; ``marker`` names one of several markers on it."""
    model = result.fit.calibrated
    values = model.check_values(values)
    frame = frame or model.frames[0]
    n = values.shape[0]
    probe = probe_set(
        model,
        values,
        "position",
        (frame,) * n if len(model.frames) > 1 else (),
        (marker,) * n if marker else (),
    )
    keys, _ = probe.point_keys(model.frames)
    layout = ErrorLayout(
        tuple(
            b for b in result.statistics.full_layout.blocks if b.kind != "marker" or b.name in keys
        )
    )
    columns = np.concatenate(
        [
            np.arange(sl.start, sl.stop)
            for b, sl in zip(
                result.statistics.full_layout.blocks, result.statistics.full_layout.slices
            )
            if b.kind != "marker" or b.name in keys
        ]
    ).astype(int)
    offsets = np.array(
        [
            o
            for b, o in zip(result.statistics.full_layout.blocks, result.fit.block_offsets)
            if b.kind != "marker" or b.name in keys
        ]
    )
    geometry = ErrorGeometry(result.fit.nominal, layout)
    registration = Registration(
        result.registration.fitted.base,
        keys,
        np.array([result.registration.fitted.marker(k) for k in keys]),
    )
    deflection = (  # where gravity bends the joints at ``values``, with the fit's payload
        Deflection(result.fit.nominal, layout, values, result.fit.payload)
        if layout.is_compliance.any()
        else None
    )
    linearizer = Linearizer(
        geometry, probe, "position", jacobian=result.options.jacobian, deflection=deflection
    )
    J = _jacobian(linearizer.evaluate(model, offsets, registration))
    cov = result.statistics.covariance[np.ix_(columns, columns)]
    variance = np.einsum("nij,jk,nik->ni", J, cov, J)
    return np.sqrt(np.maximum(variance, 0.0))


def _jacobian(lin: Linearization) -> np.ndarray:
    if lin.jacobian is None:
        raise ModcalError("internal: a linearisation without its Jacobian")
    return lin.jacobian
