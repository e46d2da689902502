"""The std a contact fit reports for its planes, points and tool point against the spread of 50
refits of the same touches under fresh noise (the Monte Carlo of tests/test_contact_std.py, with
more fits): empirical over reported std, per quantity. Prints a table; asserts nothing.

    .venv/bin/python benchmarks/bench_contact_std.py [--fits N]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import test_contact_std as mc  # noqa: E402  (the noise draws and fits of the test)

CASES = (("flush", 2, 15, 11), ("point", 3, 8, 12))  # kind, targets, touches each, seed


def _plane_ratios(results: list, name: str) -> list[tuple[str, np.ndarray]]:
    planes = [r.planes[name] for r in results]
    normals = np.array([p["normal"] for p in planes])
    mean = normals.mean(axis=0) / np.linalg.norm(normals.mean(axis=0))
    tilts = np.cross(mean, normals - mean) @ np.array(planes[0]["std"]["tilt_axes"]).T
    offsets = np.array([p["offset_m"] for p in planes])
    return [
        (f"{name} offset", mc._ratios(offsets, np.array([p["std"]["offset_m"] for p in planes]))),
        (f"{name} tilts", mc._ratios(tilts, np.array([p["std"]["tilt_rad"] for p in planes]))),
    ]


def _xyz_ratios(entries: list[dict], label: str) -> tuple[str, np.ndarray]:
    xyz = np.array([e["xyz"] for e in entries])
    return label, mc._ratios(xyz, np.array([e["std_m"] for e in entries]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fits", type=int, default=50)
    mc.FITS = parser.parse_args().fits
    print(f"empirical / reported std over {mc.FITS} refits (UR10, 0.02 mm / 0.1 mrad)")
    for kind, targets, touches, seed in CASES:
        results, truths, _ = mc._fits(kind, targets, touches, seed)
        rows = [r for name in truths.get("planes", {}) for r in _plane_ratios(results, name)]
        rows += [
            _xyz_ratios([r.points[name] for r in results], f"{name} xyz")
            for name in truths.get("points", {})
        ]
        if kind == "point":
            rows.append(_xyz_ratios([r.markers["tool0"] for r in results], "tool point xyz"))
        for label, ratios in rows:
            print(f"{kind:6s} {label:16s} " + "  ".join(f"{v:.2f}" for v in np.atleast_1d(ratios)))


if __name__ == "__main__":
    main()
