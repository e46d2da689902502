"""Residual components that share one noise level: position and rotation axes, per measured
point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NOISE_GROUP_KINDS = ("position", "orientation")


@dataclass(frozen=True, eq=False, repr=False)
class NoiseGroup:
    """Residual components sharing one noise level: ``kind`` "position" or "orientation", the
    measured point's ``key`` ("" when there is one), the data rows and the residual components."""

    kind: str
    key: str
    rows: np.ndarray
    components: slice

    @property
    def name(self) -> str:
        return f"{self.kind}:{self.key}" if self.key else self.kind


def noise_groups(
    point_index: np.ndarray, keys: tuple[str, ...], k: int, position: bool, orientation: bool
) -> tuple[NoiseGroup, ...]:
    """The groups to estimate: position axes when ``position``, rotation axes (pose data, k = 6)
    when ``orientation``, each per measured point when there are several."""
    several = len(keys) > 1
    out = []
    for kind, wanted, components in (
        ("position", position, slice(0, 3)),
        ("orientation", orientation and k == 6, slice(3, 6)),
    ):
        if wanted:
            out += [
                NoiseGroup(
                    kind, key if several else "", np.flatnonzero(point_index == i), components
                )
                for i, key in enumerate(keys)
            ]
    return tuple(out)
