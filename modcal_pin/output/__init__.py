"""After the fit: the calibrated URDF, the overlay, the `Calibration` value, the JSON report."""
