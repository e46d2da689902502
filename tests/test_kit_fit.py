"""The kit fit is the robot's: its Jacobian against finite differences, unknown markers per
mounting, robust losses against bad rows, the noise estimated, and the start kit's knowledge."""

from pathlib import Path

import numpy as np
import pytest

from modcal_pin.assembly.aim_files import load_assembly
from modcal_pin.assembly.catalog import load_catalog
from modcal_pin.engine.options import IdentifyOptions
from modcal_pin.engine.parameterisation import State, composed
from modcal_pin.engine.registration import kabsch
from modcal_pin.kit.compile import compile_with_kit
from modcal_pin.kit.fit import KitProblem, calibrate_kit
from modcal_pin.kit.kit_file import Kit
from modcal_pin.kit.kit_layout import KitLayout
from modcal_pin.kit.parameterisation import KitMeasurements, KitParameterisation
from modcal_pin.kit.simulate import Mounting, random_kit, simulate_mounting
from modcal_pin.measurements.measurement_set import MeasurementSet
from modcal_pin.measurements.probe import random_configurations
from modcal_pin.robot.loading import from_urdf_text
from modcal_pin.robot.spatial import exp6, log6_many, rigid_inverse

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "kit"
CATALOG = load_catalog()
ORDERS = [load_assembly(EXAMPLE / f"order{k}.yaml") for k in range(1, 10)]
NOISE_M, NOISE_RAD = 5e-5, 1e-4


def truth_kit(seed: int) -> Kit:
    types = {
        s: t for a in ORDERS for s, t in compile_with_kit(a, CATALOG, Kit())[1].types().items()
    }
    return random_kit(types, CATALOG, np.random.default_rng(seed))


def mounted(truth: Kit, orders, rng, poses=25, marker=None) -> list[KitMeasurements]:
    """Each order in its own random device frame (and with ``marker(rng)`` on its leaf)."""
    out = []
    for assembly in orders:
        device = exp6(np.r_[rng.uniform(-1, 1, 3), rng.uniform(-3, 3, 3)])
        offset = marker(rng) if marker else np.eye(4)
        mounting = Mounting(poses, NOISE_M, NOISE_RAD, device, offset)
        data = simulate_mounting(truth, assembly, CATALOG, mounting, rng)
        out.append(KitMeasurements(compile_with_kit(assembly, CATALOG, Kit())[1], data))
    return out


def leaf_difference(kit: Kit, reference: Kit, assembly, n: int = 100) -> float:
    """RMS position difference [m] of ``assembly``'s leaf frame compiled from ``kit`` and from
    ``reference`` at random configurations, after the best device frame between them."""
    positions = []
    for source in (kit, reference):
        compiled, _ = compile_with_kit(assembly, CATALOG, source)
        model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
        values = random_configurations(model, n, np.random.default_rng(0))
        positions.append(model.frame_placements(values)[:, :3, 3])
    device = kabsch(positions[0], positions[1])
    moved = positions[0] @ device[:3, :3].T + device[:3, 3]
    return float(np.sqrt(np.mean(np.sum((moved - positions[1]) ** 2, axis=1))))


def marker_offset(rng) -> np.ndarray:
    direction = rng.normal(size=3)
    return exp6(np.r_[0.03 * direction / np.linalg.norm(direction), rng.normal(0.0, 0.3, 3)])


@pytest.mark.parametrize("known_marker", [True, False])
def test_kit_jacobian_matches_finite_differences(known_marker):
    rng = np.random.default_rng(0)
    entries = mounted(truth_kit(0), ORDERS[:2], rng, poses=4)
    param = KitParameterisation(
        entries, KitLayout.of([e.assembly for e in entries]), "pose", known_marker
    )
    T, off = param.start(truth_kit(1))
    for k, block in enumerate(param.layout.blocks):
        if block.is_registration:
            T[k] = exp6(rng.normal(0.0, 0.3, 6))
    model = param.build(T, off, True)
    state = State(T, off, model, param.evaluate(model, T, off))
    n = param.layout.size
    J = param.jacobian(state, slice(0, param.rows), np.zeros((n, 6, param.rows))).copy()
    eps = 1e-6
    for c in range(0, n, 3):  # every third column: all kinds of block, a second's work
        dx = np.zeros(n)
        dx[c] = eps
        T2, off2 = composed(T, off, dx, param.layout, False)
        moved = param.evaluate(param.build(T2, off2, True), T2, off2).predicted
        fd = log6_many(rigid_inverse(state.linearization.predicted) @ moved) / eps
        assert np.abs(fd - J[:, :, c]).max() < 1e-6, param.layout.names[c]


def test_an_unknown_marker_per_mounting_is_estimated_with_the_kit():
    rng = np.random.default_rng(1)
    truth = truth_kit(1)
    entries = mounted(truth, ORDERS[:6], rng, marker=marker_offset)
    fit = calibrate_kit(KitProblem(tuple(entries)))
    assert fit.converged
    # the markers sit 30 mm off the leaf frames, each mounting's its own: the fit reaches the noise
    for assembly in fit.assemblies:
        assert assembly.before.rms_position_m > 1e-3
        assert assembly.after.rms_position_m < 2.5 * NOISE_M
    assert set(fit.noise["estimated"]) == {"position", "orientation"}
    assert fit.noise["estimated"]["position"] == pytest.approx(NOISE_M, rel=0.25)


def test_a_robust_loss_keeps_bad_rows_out_of_the_kit():
    rng = np.random.default_rng(2)
    truth = truth_kit(2)
    entries = mounted(truth, ORDERS[:6], rng)
    bad = []
    for entry in entries:
        data = entry.data
        rows = rng.choice(len(data), 2, replace=False)
        positions = data.positions.copy()
        positions[rows] += 0.01
        moved = MeasurementSet(
            data.joint_names, data.joint_values, positions, data.rotations, data.frames
        )
        bad.append(KitMeasurements(entry.assembly, moved))
    problem = KitProblem(tuple(bad), known_marker=True)
    plain = calibrate_kit(problem, IdentifyOptions()).kit
    robust = calibrate_kit(problem, IdentifyOptions(loss="cauchy")).kit
    clean = calibrate_kit(KitProblem(tuple(entries), known_marker=True)).kit
    names, _ = clean.covariance

    def error(kit: Kit) -> float:  # order 1's leaf against the clean kit's, after a device frame
        return leaf_difference(kit, clean, ORDERS[0])

    assert error(robust) < 0.2 * error(plain)
    assert len(names) == KitLayout.of([e.assembly for e in entries]).size


def test_a_start_kit_identifies_what_its_campaign_saw():
    """Orders 1-5 calibrated, then order 6 alone from that kit: no direction the first campaign
    determined is free again."""
    rng = np.random.default_rng(3)
    truth = truth_kit(3)
    entries = mounted(truth, ORDERS[:6], rng)
    first = calibrate_kit(KitProblem(tuple(entries[:5]), known_marker=True)).kit
    alone = calibrate_kit(KitProblem(tuple(entries[5:]), known_marker=True)).kit
    added = calibrate_kit(KitProblem(tuple(entries[5:]), start=first, known_marker=True)).kit
    assert len(added.free_directions) < len(alone.free_directions)
    assert len(added.free_directions) <= len(first.free_directions)
