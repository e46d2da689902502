"""Before anything is measured: simulation, prediction, experiment design and pose selection."""
