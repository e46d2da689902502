"""A contact experiment before anything is touched: what each planned touch would tell, which
directions a set of touches identifies under calibrate's ``max_std`` rule, and the accuracy it
predicts.

A :class:`ContactDesign` linearises the contact residuals
(:mod:`modcal_pin.engine.contact_parameterisation`) of a pool of touches at the nominal robot with
typical manufacturing errors (1 mm / 1 mrad, one fixed draw, as
:class:`~modcal_pin.planning.design.ExperimentDesign` does), the tool point at its nominal place
and the touched planes and points where the pool's touches put them. Each touch contributes its
noise-weighted regressor rows ``G_i`` (a distance pair: its two rows); the information of a set is
``M = sum G_i^T G_i`` over all the problem's parameters (robot, tool point, planes and points; m
and rad).

Which directions the fit identifies is counted as :func:`~modcal_pin.engine.contact_fit.
identify_contacts` decides it (:mod:`modcal_pin.engine.subspace`, registration first): the tool
point's and the targets' directions whose singular value exceeds ``1 / max_std`` (standard
deviation below ``max_std`` at the stated noise), then the robot's, with the registration's range
projected out, by the same rule. The fit's covariance is ``T (T^T M T)^-1 T^T`` over those
directions ``T``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.contact_parameterisation import ContactParameterisation, KnownTargets
from ..engine.defaults import CONTACT_MAX_STD
from ..engine.error_geometry import ErrorGeometry, apply_errors
from ..engine.error_model import ErrorLayout
from ..engine.options import IdentifyOptions
from ..engine.parameterisation import State
from ..engine.registration import Registration
from ..engine.residuals import Linearizer
from ..measurements.contacts import ContactSet
from ..measurements.probe import probe_set, random_configurations
from ..robot.model import KinematicModel
from ..robot.spatial import hat3
from .simulate import random_errors

RANK_RTOL = 1e-9  # as IdentifyOptions.rank_rtol
FK_POSES = 300  # random configurations the predicted FK error is averaged over


@dataclass(frozen=True)
class Identified:
    """What a set of touches identifies: ``registration`` and ``robot`` directions counted by the
    ``max_std`` rule, ``basis`` (n, r) those directions (orthonormal columns, registration first)
    and ``left_out``: the directions numerically seen but no better than ``max_std``."""

    registration: int
    robot: int
    basis: np.ndarray
    left_out: int

    @property
    def count(self) -> int:
        return self.registration + self.robot


@dataclass(frozen=True)
class Spectra:
    """The eigenvalues (ascending) and vectors of information matrices (B, n, n), registration
    first: ``registration`` (B, nr) of its own block, ``robot`` (B, nb) of the robot's Schur
    complement (the registration's numerically seen range taken out), and per matrix the
    ``numeric`` threshold and the ``floor`` a direction must pass to count (eigenvalues)."""

    registration: np.ndarray
    registration_vectors: np.ndarray
    robot: np.ndarray
    robot_vectors: np.ndarray
    numeric: np.ndarray
    floor: np.ndarray

    @property
    def kept(self) -> tuple[np.ndarray, np.ndarray]:
        """Which registration and robot directions count (B, nr), (B, nb)."""
        floor = self.floor[:, None]
        return self.registration > floor, self.robot > floor


def spectra(
    Ms: np.ndarray, is_registration: np.ndarray, max_std: float, rtol: float = RANK_RTOL
) -> Spectra:
    """The :class:`Spectra` of ``Ms`` (B, n, n; noise-weighted, SI), as the contact fit cuts
    them: a direction counts when its singular value exceeds ``rtol`` times the largest (that of
    the registration's block or the largest robot column) and ``1 / max_std`` (0: no limit)."""
    reg, rob = np.flatnonzero(is_registration), np.flatnonzero(~is_registration)
    lam_r, V_r = np.linalg.eigh(Ms[:, reg][:, :, reg])
    column = np.diagonal(Ms, axis1=1, axis2=2)[:, rob].max(axis=1)
    top = np.maximum(lam_r[:, -1] if reg.size else 0.0, column)
    numeric = rtol**2 * np.where(top > 0, top, np.inf)
    seen = lam_r > numeric[:, None]
    U = V_r * np.where(seen, 1.0 / np.sqrt(np.where(seen, lam_r, 1.0)), 0.0)[:, None, :]
    projected = np.swapaxes(U, 1, 2) @ Ms[:, reg][:, :, rob]
    schur = Ms[:, rob][:, :, rob] - np.swapaxes(projected, 1, 2) @ projected
    lam_b, V_b = np.linalg.eigh(schur)
    floor = np.maximum(numeric, 1.0 / max_std**2 if max_std else 0.0)
    return Spectra(lam_r, V_r, lam_b, V_b, numeric, floor)


def identified_directions(
    M: np.ndarray, is_registration: np.ndarray, max_std: float, rtol: float = RANK_RTOL
) -> Identified:
    """The directions the information ``M`` (n, n) identifies, registration first, as the contact
    fit counts them (:func:`spectra`)."""
    s = spectra(M[None], is_registration, max_std, rtol)
    keep_r, keep_b = (k[0] for k in s.kept)
    reg, rob = np.flatnonzero(is_registration), np.flatnonzero(~is_registration)
    basis = np.zeros((len(M), int(keep_r.sum() + keep_b.sum())))
    basis[reg, : keep_r.sum()] = s.registration_vectors[0][:, keep_r]
    basis[rob, keep_r.sum() :] = s.robot_vectors[0][:, keep_b]
    numeric = s.numeric[0]
    left_out = int(np.sum(s.registration[0] > numeric) + np.sum(s.robot[0] > numeric))
    left_out -= basis.shape[1]
    return Identified(int(keep_r.sum()), int(keep_b.sum()), basis, left_out)


def covariance(M: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """The fit's covariance (n, n) [m^2, rad^2] within the directions ``basis`` (n, r)."""
    if not basis.shape[1]:
        return np.zeros_like(M)
    return basis @ np.linalg.solve(basis.T @ M @ basis, basis.T)


@dataclass(frozen=True)
class ContactPrediction:
    """What calibrating on a set of touches should achieve (SI): ``identified`` directions (and
    the pool's ``pool_directions`` for comparison), ``fk_rms_m`` the RMS FK error of the measured
    frame's origin after a rigid registration, within the identified directions, and per kind
    ``heldout`` {kind: {rms_m, rms_rad}}: the RMS residual of new touches of the same targets
    (noise included). Directions left out (``identified.left_out``) are not in these figures."""

    identified: Identified
    pool_directions: int
    fk_rms_m: float
    heldout: dict

    def as_dict(self) -> dict:
        return {
            "identified_directions": self.identified.count,
            "identified_registration": self.identified.registration,
            "identified_robot": self.identified.robot,
            "left_out_directions": self.identified.left_out,
            "pool_directions": self.pool_directions,
            "fk_rms_m": self.fk_rms_m,
            "heldout": self.heldout,
        }


class ContactDesign:
    """The linearised contact experiment of ``model`` over the touches ``pool``.

    ``layout``: the robot's error blocks (as calibrate uses them); ``known_marker``: the tool point
    is the measured frame's origin (else estimated, nominally at ``marker`` (3,) [m] in that
    frame); ``known``: the planes and points given beforehand (the others are estimated);
    ``noise`` (m, rad): the contact noise that weights the residuals; ``max_std``: calibrate's
    rule (default :data:`~modcal_pin.engine.defaults.CONTACT_MAX_STD`)."""

    def __init__(
        self,
        model: KinematicModel,
        pool: ContactSet,
        layout: ErrorLayout,
        tool: tuple[bool, np.ndarray, KnownTargets],
        noise: tuple[float, float],
        max_std: float = CONTACT_MAX_STD,
    ) -> None:
        known_marker, marker, known = tool
        self.model, self.pool, self.layout, self.max_std = model, pool, layout, max_std
        self.noise_m, self.noise_rad = float(noise[0]), float(noise[1])
        param = ContactParameterisation(model, pool, layout, IdentifyOptions(), known_marker, known)
        self.parameterisation = param
        drawn = random_errors(layout, np.random.default_rng(0), 1e-3, 1e-3, 1e-3)
        self.typical_robot = apply_errors(model, drawn)
        T = param.nominal_transforms.copy()
        for k in param.marker_blocks.values():
            T[k][:3, 3] = marker
        off = np.zeros(len(param.layout.blocks))
        T = param.registered(T, param.evaluate(self.typical_robot, T, off))
        state = State(T, off, self.typical_robot, param.evaluate(self.typical_robot, T, off))
        n, rows = param.layout.size, param.rows
        jacobian = param.jacobian(state, slice(0, rows), np.zeros((n, 3, rows))).copy()
        self.jacobian = jacobian  # (rows, 3, n), SI, unweighted
        weights = param.residual_weights(self.noise_m, self.noise_rad)
        self.is_registration = param.layout.is_registration
        unit = 2 if pool.kinds and pool.kinds[0] == "distance" else 1
        self.touch_rows = np.arange(len(pool)).reshape(-1, unit)  # (candidates, rows each)
        weighted = jacobian * weights[:, :, None]
        self.candidate_rows = weighted[self.touch_rows].reshape(len(self.touch_rows), -1, n)
        self.fk_weights = self._fk_weights(np.random.default_rng(1))
        self.pool_directions = self.identified(self.information(np.arange(self.size))).count

    @property
    def size(self) -> int:
        """The number of candidates: touches, or distance pairs."""
        return len(self.touch_rows)

    def information(self, chosen: np.ndarray) -> np.ndarray:
        """The information (n, n) of the candidates ``chosen``."""
        rows = self.candidate_rows[np.asarray(chosen, dtype=int)].reshape(-1, self.layout_size)
        return rows.T @ rows

    @property
    def layout_size(self) -> int:
        return self.parameterisation.layout.size

    def identified(self, M: np.ndarray) -> Identified:
        return identified_directions(M, self.is_registration, self.max_std)

    def _fk_weights(self, rng: np.random.Generator) -> np.ndarray:
        """``W`` (n, n): the mean over random configurations of ``J^T J`` of the measured frame's
        origin (the frames' in turn, when there are several), its rigid motion taken out (what a
        rigid registration removes), robot columns only (the tool point and targets do not move
        the frame)."""
        model, n = self.model, self.layout_size
        values = random_configurations(model, FK_POSES, rng)
        several = len(model.frames) > 1
        frames = tuple(model.frames[i % len(model.frames)] for i in range(FK_POSES))
        probe = probe_set(model, values, "pose", frames if several else ())
        linearizer = Linearizer(
            ErrorGeometry(model, self.layout), probe, "pose", "world", "adjoint"
        )
        offsets = np.zeros(len(self.layout.blocks))
        identity = Registration.identity(linearizer.keys)
        lin = linearizer.evaluate(self.typical_robot, offsets, identity, with_jacobian=False)
        J = linearizer.jacobian(self.typical_robot, offsets, identity)
        p = lin.predicted[:, :3, 3]
        dp = J[:, :3] - hat3(p) @ J[:, 3:]  # (N, 3, n_robot)
        rigid = np.concatenate([np.tile(np.eye(3), (len(p), 1, 1)), -hat3(p)], axis=2)
        G = np.einsum("nki,nkj->ij", rigid, rigid)
        C = np.einsum("nki,nkj->ij", rigid, dp)
        robot = np.einsum("nki,nkj->ij", dp, dp) - C.T @ np.linalg.solve(G, C)
        W = np.zeros((n, n))
        W[: dp.shape[2], : dp.shape[2]] = robot / len(p)  # the robot's blocks come first
        return W

    def predict(self, chosen: np.ndarray) -> ContactPrediction:
        """The :class:`ContactPrediction` of calibrating on the candidates ``chosen``."""
        M = self.information(chosen)
        found = self.identified(M)
        cov = covariance(M, found.basis)
        fk = float(np.sqrt(max(np.trace(self.fk_weights @ cov), 0.0)))
        return ContactPrediction(found, self.pool_directions, fk, self._heldout(cov))

    def _heldout(self, cov: np.ndarray) -> dict:
        """Per kind, the predicted RMS residual of new touches like the pool's: the model's
        variance at them plus the noise of each component."""
        spread = np.einsum("rki,ij,rkj->rk", self.jacobian, cov, self.jacobian)  # (rows, 3)
        out = {}
        for kind in dict.fromkeys(self.pool.kinds):
            rows = self.pool.rows_of(kind)
            rows = rows[::2] if kind == "distance" else rows
            lengths = 3 if kind == "point" else 1
            model = float(np.mean(np.sum(spread[rows, :lengths], axis=1)))
            out[kind] = {"rms_m": float(np.sqrt(model + lengths * self.noise_m**2))}
            if kind == "flush":
                tilt = float(np.mean(np.sum(spread[rows, 1:], axis=1)))
                out[kind]["rms_rad"] = float(np.sqrt(tilt + 2 * self.noise_rad**2))
        return out
