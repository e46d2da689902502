"""The identification engine: error model, residuals, objective, solver, statistics, `identify`."""
