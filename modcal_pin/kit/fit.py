"""Calibrating a kit: one set of instance errors fitted to the measurements of several assemblies.

Each assembly was mounted anew, so each has its own device frame (a 6-DoF registration); the
measured frames are its leaf modules' end-effector frames (the module frames themselves). The
unknowns are the instance errors of :mod:`modcal_pin.kit.chain` (m, rad) and the registrations.
Each Gauss-Newton iteration stacks every assembly's noise-weighted residuals and Jacobians,
takes the identifiable subspace with the registrations served first (:mod:`modcal_pin.engine.subspace`),
and composes the step onto the errors (twists right-multiplied, offsets added). A starting kit
with a covariance adds its information as a prior, so that a new assembly adds to what was known.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..engine.diagnostics import (
    NEGLIGIBLE,
    Combination,
    ErrorStats,
    error_stats,
    null_space_combinations,
)
from ..engine.registration import initial_registration
from ..engine.subspace import registration_first
from ..exceptions import InvalidValueError
from ..measurements.measurement_set import MeasurementSet
from ..robot.spatial import adjoint, exp6, log6, log6_many
from .chain import KitAssembly, parameter_names
from .kit_file import Kit

MAX_HALVINGS = 30
_SOCKET_NAME = re.compile(r"^(.+)\.([+-][xyz])\.(?:dx|dy|dz|rx|ry|rz)$")
_CONNECTOR_NAME = re.compile(r"^(.+)\.(?:dx|dy|dz|rx|ry|rz)$")


@dataclass(frozen=True)
class KitLayout:
    """The kit parameters some assemblies use: ``keys`` ("socket", serial, face), ("offset", serial)
    or ("connector", serial) in order, each key's first column, and the component names."""

    keys: tuple
    columns: dict = field(repr=False)
    names: tuple[str, ...] = field(repr=False)

    @classmethod
    def of(cls, assemblies, names=()) -> KitLayout:
        """The parameters the ``assemblies`` use, then those of the parameter ``names`` (of a
        starting kit's calibration) that they do not."""
        keys: list = []
        for ka in assemblies:
            for d in ka.dyads:
                keys += [("socket", *d.parent_socket), ("socket", *d.child_socket)]
                if d.driver is not None:
                    keys.append(("offset", d.driver_serial))
                keys.append(("connector", d.connector))
        keys = list(dict.fromkeys(keys + [parameter_key(name) for name in names]))
        columns, names, c = {}, [], 0
        for key in keys:
            columns[key] = c
            names += parameter_names(key)
            c += 1 if key[0] == "offset" else 6
        return cls(tuple(keys), columns, tuple(names))

    @property
    def size(self) -> int:
        return len(self.names)

    def values(self, kit: Kit) -> np.ndarray:
        x = np.zeros(self.size)
        for key, c in self.columns.items():
            if key[0] == "socket":
                x[c : c + 6] = kit.socket_error(key[1], key[2])
            elif key[0] == "offset":
                x[c] = kit.joint_offset(key[1])
            else:
                x[c : c + 6] = kit.connector_error(key[1])
        return x

    def updated(self, kit: Kit, dx: np.ndarray, types: dict) -> Kit:
        """``kit`` after the step ``dx``: twists right-multiplied (``Exp(e) Exp(de)``), offsets added."""
        modules = {s: (t, dict(sockets), off) for s, (t, sockets, off) in kit.modules.items()}
        connectors = dict(kit.connectors)
        for key, c in self.columns.items():
            serial = key[1]
            if key[0] == "connector":
                connectors[serial] = (
                    types[serial],
                    log6(exp6(kit.connector_error(serial)) @ exp6(dx[c : c + 6])),
                )
                continue
            kind, sockets, offset = modules.get(serial, (types[serial], {}, 0.0))
            if key[0] == "socket":
                sockets[key[2]] = log6(exp6(kit.socket_error(serial, key[2])) @ exp6(dx[c : c + 6]))
            else:
                offset += float(dx[c])
            modules[serial] = (kind, sockets, offset)
        return Kit(modules, connectors)


def parameter_key(name: str) -> tuple:
    """The parameter key of a component name (``R-001.+z.dx``, ``R-001.joint_offset``, ``J-001.dx``)."""
    match = _SOCKET_NAME.match(name)
    if match:
        return ("socket", match.group(1), match.group(2))
    if name.endswith(".joint_offset"):
        return ("offset", name[: -len(".joint_offset")])
    match = _CONNECTOR_NAME.match(name)
    if not match:
        raise InvalidValueError(
            f"kit parameter {name!r}; expected SERIAL.FACE.dx (sockets), SERIAL.joint_offset or "
            "SERIAL.dx (connectors), with dx, dy, dz, rx, ry or rz"
        )
    return ("connector", match.group(1))


@dataclass(frozen=True)
class AssemblyFit:
    """One assembly's registration (T_device_base) and RMS errors: ``before`` the starting kit with
    the closed-form registration (Kabsch on the positions), ``after`` the calibrated kit with the
    fitted one; ``validation`` the same two on held-out rows of the same mounting, when given."""

    name: str
    registration: np.ndarray
    before: ErrorStats
    after: ErrorStats
    validation: tuple[ErrorStats, ErrorStats] | None


@dataclass(frozen=True)
class KitCalibration:
    """The calibrated ``kit`` (values, std, identified flags, free directions, covariance) and how
    the fit went; ``sockets`` says per instance socket (``serial face``) whether the data calibrated
    each of its components on its own (``calibrated``), some only in combinations with other
    parameters (``partly``), or none at all (``not``)."""

    kit: Kit
    layout: KitLayout
    assemblies: tuple[AssemblyFit, ...]
    n_identifiable: int
    unidentifiable: tuple[Combination, ...]
    sockets: dict
    iterations: int
    converged: bool
    stop_reason: str
    sigma_scale: float


class _Problem:
    """The stacked residuals and Jacobians of all assemblies at a kit and registrations."""

    def __init__(
        self, entries, layout: KitLayout, measure: str, noise_m: float, noise_rad: float, prior
    ):
        self.entries, self.layout, self.measure, self.prior = entries, layout, measure, prior
        self.k = 6 if measure == "pose" else 3
        self.w = np.array([1 / noise_m] * 3 + [1 / noise_rad] * 3)[: self.k]
        self.n = layout.size + 6 * len(entries)

    def predict(self, ka: KitAssembly, kit: Kit, data: MeasurementSet, G: np.ndarray):
        values = data.values_for(ka.joint_names)
        poses = ka.module_poses(kit, values)
        leaf_of = data.frame_index_for(ka.compiled.leaf_frames)
        M = np.stack([poses[ka.leaves[i]][n] for n, i in enumerate(leaf_of)])
        return G @ M, M, values, leaf_of

    def residuals(self, pred: np.ndarray, data: MeasurementSet) -> np.ndarray:
        if self.measure == "position":
            return data.positions - pred[:, :3, 3]
        return log6_many(np.linalg.inv(pred) @ data.transforms)

    def linearize(self, kit: Kit, G_all, with_jacobian: bool = True):
        """Weighted residual vector (m,) and Jacobian (m, n), or just the residual."""
        ys, As = [], []
        for a, (ka, data, _) in enumerate(self.entries):
            pred, M, values, leaf_of = self.predict(ka, kit, data, G_all[a])
            r = self.residuals(pred, data)
            ys.append((r * self.w).reshape(-1))
            if not with_jacobian:
                continue
            J = np.zeros((len(data), 6, self.n))
            for i, leaf in enumerate(ka.leaves):
                rows = leaf_of == i
                J[rows, :, : self.layout.size] = ka.jacobian(
                    kit, values[rows], leaf, self.layout.columns
                )
            start = self.layout.size + 6 * a
            J[:, :, start : start + 6] = adjoint(np.linalg.inv(M))
            if self.measure == "position":
                J = pred[:, :3, :3] @ J[:, :3, :]
            As.append((J * self.w[None, :, None]).reshape(-1, self.n))
        y = np.concatenate(ys)
        if self.prior is not None:
            L, x0 = self.prior
            y = np.concatenate([y, L @ (x0 - self.layout.values(kit))])
            if with_jacobian:
                As.append(np.hstack([L, np.zeros((L.shape[0], self.n - self.layout.size))]))
        return y, (np.vstack(As) if with_jacobian else None)


def calibrate_kit(
    entries,
    measure: str = "pose",
    *,
    noise_m: float = 5e-5,
    noise_rad: float = 1e-4,
    start: Kit | None = None,
    max_iterations: int = 50,
    max_std: float = 0.005,
    rank_rtol: float = 1e-9,
) -> KitCalibration:
    """Fit the instance errors to ``entries``: (KitAssembly, measurements, held-out measurements or
    None) per assembly, each in its own device frame. ``start``: a kit to start from; its covariance
    (if any) becomes a prior. Noise levels per axis [m, rad]; they weight the residuals. ``max_std``
    [m or rad]: a combination the data determine no better than this, at the noise levels given, is
    left free (5 mm / 5 mrad by default, beyond any manufacturing error of a module, so that what is
    kept is what the data say)."""
    if not entries:
        raise InvalidValueError("calibrate_kit needs at least one assembly with measurements")
    start = start or Kit()
    types: dict = {}
    for ka, _, _ in entries:
        for serial, kind in ka.types().items():
            known = start.type_of(serial) or types.get(serial)
            if known is not None and known != kind:
                raise InvalidValueError(
                    f"serial {serial!r} is a {kind} in assembly {ka.assembly.name!r} but a {known} "
                    "in the kit or another assembly; one serial is one physical instance"
                )
            types[serial] = kind
    layout = KitLayout.of(
        [ka for ka, _, _ in entries], start.covariance[0] if start.covariance else ()
    )
    if not layout.size:
        raise InvalidValueError(
            "the assemblies have no joints, so nothing of their instances can be calibrated"
        )
    for key in layout.keys:
        types.setdefault(key[1], start.type_of(key[1]) or "")
    problem = _Problem(entries, layout, measure, noise_m, noise_rad, _prior(start, layout))
    G0 = [_registered(problem, ka, start, data) for ka, data, _ in entries]
    kit, G, summary, sub, y, A = _iterate(
        problem, start, G0, types, max_iterations, max_std, rank_rtol
    )
    return _result(problem, entries, kit, G, G0, summary, sub, y, A, start)


def _prior(start: Kit, layout: KitLayout):
    """Rows ``L`` (r, n_kit) with ``L^T L`` the start kit's information, and its values, or None."""
    if start.covariance is None:
        return None
    names, C = start.covariance
    index = {n: k for k, n in enumerate(layout.names)}
    shared = [k for k, n in enumerate(names) if n in index]
    if not shared:
        return None
    lam, V = np.linalg.eigh(C[np.ix_(shared, shared)])
    keep = lam > 1e-12 * max(lam.max(), 1e-300)
    rows = (V[:, keep] / np.sqrt(lam[keep])).T
    L = np.zeros((rows.shape[0], layout.size))
    L[:, [index[names[k]] for k in shared]] = rows
    return L, layout.values(start)


def _registered(problem: _Problem, ka: KitAssembly, kit: Kit, data: MeasurementSet) -> np.ndarray:
    """The closed-form device frame of one assembly's data against the kit's prediction."""
    _, M, _, _ = problem.predict(ka, kit, data, np.eye(4))
    rotations = data.rotations if problem.measure == "pose" else None
    return initial_registration(
        M, data.positions, rotations, np.zeros(len(data), int), ("leaf",), base=True, markers=False
    ).base


def _stats(problem: _Problem, ka, kit, data, G) -> ErrorStats:
    pred, _, _, _ = problem.predict(ka, kit, data, G)
    return error_stats(pred, data, problem.measure)


def _subspace(problem: _Problem, A: np.ndarray, max_std: float, rank_rtol: float):
    """The identifiable subspace at a point, registrations first, without the directions determined no
    better than ``max_std`` at the noise levels given (the rows of ``A`` are in units of it). Not at
    the residuals' own level: far from the fit the model error inflates it, and every direction
    would look undetermined."""
    registration = np.zeros(problem.n, bool)
    registration[problem.layout.size :] = True
    return registration_first(
        A, registration, np.ones(problem.n, bool), rank_rtol, 1.0 / max_std if max_std else 0.0
    )


def _iterate(problem: _Problem, kit: Kit, G, types, max_iterations, max_std, rank_rtol):
    """Gauss-Newton with step halving from ``kit`` and the registrations ``G``."""
    reason, converged, iterations = "reached the iteration limit", False, 0
    y, A = problem.linearize(kit, G)
    cost = float(y @ y)
    for iteration in range(1, max_iterations + 1):
        iterations = iteration
        sub = _subspace(problem, A, max_std, rank_rtol)
        step = sub.basis @ np.linalg.lstsq(A @ sub.basis, y, rcond=None)[0]
        for _ in range(MAX_HALVINGS):
            trial_kit = problem.layout.updated(kit, step[: problem.layout.size], types)
            trial_G = [
                g @ exp6(step[problem.layout.size + 6 * a : problem.layout.size + 6 * a + 6])
                for a, g in enumerate(G)
            ]
            trial_y, _ = problem.linearize(trial_kit, trial_G, with_jacobian=False)
            if float(trial_y @ trial_y) <= cost * (1 + 1e-12):
                break
            step = step / 2
        else:
            reason = "no step reduced the cost"
            break
        previous = cost
        kit, G = trial_kit, trial_G
        y, A = problem.linearize(kit, G)
        cost = float(y @ y)
        if np.linalg.norm(step) < 1e-12:
            converged, reason = True, "step below tolerance"
            break
        if previous - cost <= 1e-10 * previous:
            converged, reason = True, "cost change below tolerance"
            break
    sub = _subspace(problem, A, max_std, rank_rtol)
    return kit, G, dict(iterations=iterations, converged=converged, stop_reason=reason), sub, y, A


def _result(problem, entries, kit, G, G0, summary, sub, y, A, start) -> KitCalibration:
    layout = problem.layout
    n_kit = layout.size
    dof = max(len(y) - sub.rank, 1)
    sigma2 = float(y @ y) / dof
    B = A @ sub.basis
    cov = sub.basis @ np.linalg.pinv(B.T @ B) @ sub.basis.T * sigma2
    null = sub.null[:, :n_kit] if sub.null.size else np.zeros((0, n_kit))
    null = null[np.linalg.norm(null, axis=1) > 1e-9]
    identified = np.linalg.norm(null, axis=0) < NEGLIGIBLE if null.size else np.ones(n_kit, bool)
    std = np.sqrt(np.maximum(np.diag(cov)[:n_kit], 0.0))
    names = layout.names
    free = tuple({names[i]: float(c) for i, c in enumerate(row) if abs(c) > 1e-9} for row in null)
    merged_modules = {**start.modules, **kit.modules}
    merged_connectors = {**start.connectors, **kit.connectors}
    calibrated = Kit(
        merged_modules,
        merged_connectors,
        {n: float(s) for n, s in zip(names, std)},
        {n: bool(f) for n, f in zip(names, identified)},
        free,
        (names, cov[:n_kit, :n_kit]),
    )
    fits = []
    for (ka, data, held_out), g, g0 in zip(entries, G, G0):
        validation = None
        if held_out is not None:
            validation = (
                _stats(problem, ka, start, held_out, g0),
                _stats(problem, ka, kit, held_out, g),
            )
        fits.append(
            AssemblyFit(
                ka.assembly.name,
                g,
                _stats(problem, ka, start, data, g0),
                _stats(problem, ka, kit, data, g),
                validation,
            )
        )
    seen = np.linalg.norm(sub.basis[:n_kit], axis=1) > 1e-6  # in some identified combination
    sockets = {}
    for key, c in layout.columns.items():
        if key[0] == "socket":
            flags = identified[c : c + 6]
            sockets[f"{key[1]} {key[2]}"] = (
                "calibrated" if flags.all() else "partly" if seen[c : c + 6].any() else "not"
            )
    return KitCalibration(
        calibrated,
        layout,
        tuple(fits),
        len(sub.robot_singular_values),
        null_space_combinations(null, names),
        sockets,
        sigma_scale=float(np.sqrt(sigma2)),
        **summary,
    )
