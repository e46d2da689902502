"""A kit's parameterisation for the solver: instance errors shared by several assemblies, each
assembly with its own device frame and marker offsets.

The parameters are the kit's (a twist per socket and connector, right-multiplied on its error,
and the joint offsets: :mod:`modcal_pin.kit.chain`), then per assembly a ``base`` block (its
device frame ``D``: each assembly was mounted anew) and, unless the data measure the leaf
frames themselves, a ``marker`` block per measured point (``X``). A row measures
``D M(q) X``, ``M`` the leaf module's pose in the base module's frame; residuals and Jacobians
follow :mod:`modcal_pin.engine.residuals` (local pose residuals; position residuals in the
device frame). Block transforms hold the errors themselves (``Exp(e)``, the nominal is the
identity), so the prior's values are the kit's errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.error_model import ErrorBlock, ErrorLayout
from ..engine.parameterisation import State
from ..engine.priors import InformationPrior
from ..engine.registration import Observed, initial_registration
from ..engine.residuals import Linearization
from ..exceptions import InvalidValueError
from ..measurements.measurement_set import MeasurementSet
from ..robot.spatial import adjoint, exp6, log6_many, rigid_inverse
from .chain import KitAssembly
from .kit_file import Kit
from .kit_layout import KitLayout
from .timor_chain import TimorKitAssembly
from .timor_entries import TimorInstance, is_timor_key


@dataclass(frozen=True, eq=False)
class KitMeasurements:
    """One mounting of an assembly: its instances, the measurements of its leaf frames in its
    device frame, and held-out rows of the same mounting (or None)."""

    assembly: KitAssembly | TimorKitAssembly
    data: MeasurementSet
    held_out: MeasurementSet | None = None


class _Rows:
    """What one assembly's rows need at every evaluation: joint values, leaf of each row, measured
    points, the measured values, and where they sit among all rows."""

    def __init__(self, entry: KitMeasurements, measure: str, start: int):
        ka, data = entry.assembly, entry.data
        self.assembly, self.data = ka, data
        self.values = data.values_for(ka.joint_names)
        self.leaf_of = data.frame_index_for(ka.compiled.leaf_frames)
        self.keys, self.point_index = data.point_keys(ka.compiled.leaf_frames)
        self.measured = data.transforms if measure == "pose" else data.positions
        self.slice = slice(start, start + len(data))


class KitParameterisation:
    """The kit's parameters over several mountings (:class:`KitMeasurements`)."""

    def __init__(
        self,
        entries: list[KitMeasurements],
        layout: KitLayout,
        measure: str,
        known_marker: bool,
    ):
        self.kit_layout, self.measure = layout, measure
        self.known: InformationPrior | None = None
        self.k = 6 if measure == "pose" else 3
        self.parts, start = [], 0
        for entry in entries:
            self.parts.append(_Rows(entry, measure, start))
            start += len(entry.data)
        self.rows = start
        self.row_blocks = [part.slice for part in self.parts]  # an assembly sees its own instances
        prismatic: set = set().union(*(e.assembly.prismatic() for e in entries))
        blocks = list(layout.error_blocks(prismatic))
        self.base_blocks, self.marker_blocks = [], []
        for a, part in enumerate(self.parts):
            self.base_blocks.append(len(blocks))
            blocks.append(ErrorBlock("base", f"{a + 1}:{part.assembly.assembly.name}"))
            markers = {}
            for key in () if known_marker else part.keys:
                markers[key] = len(blocks)
                blocks.append(ErrorBlock("marker", f"{a + 1}:{key}", translation_only=self.k == 3))
            self.marker_blocks.append(markers)
        self.layout = ErrorLayout(tuple(blocks))
        # noise groups: one per measured point name over all mountings (one tracker, one noise)
        self.keys = tuple(dict.fromkeys(key for p in self.parts for key in p.keys))
        self.point_index = np.concatenate(
            [np.array([self.keys.index(k) for k in p.keys])[p.point_index] for p in self.parts]
        )
        sigmas = [p.data.position_sigma for p in self.parts]
        self.position_sigma = None if all(s is None for s in sigmas) else _sigmas(self.parts)
        self.types = {s: t for e in entries for s, t in e.assembly.types().items()}

    @property
    def nominal_transforms(self) -> np.ndarray:
        return np.tile(np.eye(4), (len(self.layout.blocks), 1, 1))

    def start(self, kit: Kit) -> tuple[np.ndarray, np.ndarray]:
        """Block transforms and offsets of ``kit``, the registrations at the identity."""
        T, off = self.nominal_transforms, np.zeros(len(self.layout.blocks))
        values = self.kit_layout.values(kit)
        kit_blocks = zip(self.layout.blocks[: len(self.kit_layout.keys)], self.layout.slices)
        for k, (b, sl) in enumerate(kit_blocks):
            if b.kind == "offset":
                off[k] = values[sl.start]
            else:
                T[k] = exp6(values[sl])
        return T, off

    def parameters(self, T: np.ndarray, off: np.ndarray) -> np.ndarray:
        out = np.zeros(self.layout.size)
        twists = log6_many(T)  # the blocks' transforms are rigid: composed with Exp
        for k, (b, sl) in enumerate(zip(self.layout.blocks, self.layout.slices)):
            out[sl] = off[k] if b.kind == "offset" else twists[k, : b.size]
        return out

    def build(self, T: np.ndarray, off: np.ndarray, rigid: bool) -> Kit:
        """The kit at the point (``rigid`` is always so: a kit's errors compose with Exp)."""
        values = self.parameters(T, off)[: self.kit_layout.size]
        modules: dict = {}
        connectors: dict = {}
        timor: dict = {}
        for key, c in self.kit_layout.columns.items():
            serial = key[1]
            if is_timor_key(key):
                entry = timor.setdefault(serial, (self.types.get(serial, ""), {}, {}, {}))
                table = entry[1 + ("timor_connector", "timor_joint", "timor_offset").index(key[0])]
                table[key[2]] = float(values[c]) if key[0] == "timor_offset" else values[c : c + 6]
                continue
            if key[0] == "connector":
                connectors[serial] = (self.types.get(serial, ""), values[c : c + 6])
                continue
            kind, sockets, offset = modules.get(serial, (self.types.get(serial, ""), {}, 0.0))
            if key[0] == "socket":
                sockets[key[2]] = values[c : c + 6]
            else:
                offset = float(values[c])
            modules[serial] = (kind, sockets, offset)
        instances = {serial: TimorInstance(*entry) for serial, entry in timor.items()}
        return Kit(modules, connectors, timor=instances)

    def registration(self, T: np.ndarray, a: int, keys: tuple[str, ...]) -> tuple:
        """Assembly ``a``'s device frame (4, 4) and the marker transforms (len(keys), 4, 4)."""
        markers = self.marker_blocks[a]
        X = np.array([T[markers[key]] if key in markers else np.eye(4) for key in keys])
        return T[self.base_blocks[a]], X

    def predict(self, kit: Kit, T: np.ndarray, a: int, data: MeasurementSet) -> np.ndarray:
        """What the device measures (N, 4, 4) of assembly ``a`` at the rows of ``data`` (held-out
        rows of the same mounting)."""
        rows = _Rows(KitMeasurements(self.parts[a].assembly, data), self.measure, 0)
        return self._predicted(kit, T, a, rows)

    def _predicted(self, kit: Kit, T: np.ndarray, a: int, rows: _Rows) -> np.ndarray:
        """``D M X`` (N, 4, 4) of assembly ``a`` at ``rows``."""
        poses = rows.assembly.module_poses(kit, rows.values)
        M = np.empty((len(rows.values), 4, 4))
        for i, leaf in enumerate(rows.assembly.leaves):
            inside = rows.leaf_of == i
            M[inside] = poses[leaf][inside]
        device, X = self.registration(T, a, rows.keys)
        return device @ M @ X[rows.point_index]

    def evaluate(self, model: Kit, T: np.ndarray, off: np.ndarray) -> Linearization:
        residuals, predicted = np.empty((self.rows, self.k)), np.empty((self.rows, 4, 4))
        for a, part in enumerate(self.parts):
            pred = self._predicted(model, T, a, part)
            predicted[part.slice] = pred
            if self.measure == "pose":
                residuals[part.slice] = log6_many(rigid_inverse(pred) @ part.measured)
            else:
                residuals[part.slice] = part.measured - pred[:, :3, 3]
        return Linearization(residuals, None, predicted)

    def jacobian(self, state: State, rows: slice, out: np.ndarray) -> np.ndarray:
        for a, part in enumerate(self.parts):
            lo, hi = max(rows.start, part.slice.start), min(rows.stop, part.slice.stop)
            if lo >= hi:
                continue
            local = np.arange(lo - part.slice.start, hi - part.slice.start)
            J = self._assembly_jacobian(state, a, local)
            if self.measure == "position":
                J = state.linearization.predicted[lo:hi, :3, :3] @ J[:, :3]
            c = out.shape[1]
            out[:, :, lo - rows.start : hi - rows.start] = J[:, :c].transpose(2, 1, 0)
        return out.transpose(2, 1, 0)

    def _assembly_jacobian(self, state: State, a: int, local: np.ndarray) -> np.ndarray:
        """The local-frame Jacobian (len, 6, n) of assembly ``a``'s predictions at its ``local``
        rows."""
        part, kit = self.parts[a], state.model
        J = np.zeros((len(local), 6, self.layout.size))
        device, X = self.registration(state.T, a, part.keys)
        X_rows = X[part.point_index[local]]
        X_inverse = adjoint(rigid_inverse(X_rows))
        for i, leaf in enumerate(part.assembly.leaves):
            inside = part.leaf_of[local] == i
            if inside.any():
                leaf_J = part.assembly.jacobian(
                    kit, part.values[local[inside]], leaf, self.kit_layout.columns
                )
                J[inside, :, : leaf_J.shape[2]] = X_inverse[inside] @ leaf_J
        predicted = state.linearization.predicted[part.slice][local]  # D M X
        base = self.layout.slices[self.base_blocks[a]]
        J[:, :, base] = adjoint(rigid_inverse(predicted) @ device)  # Ad((M X)^-1)
        for key, k in self.marker_blocks[a].items():  # right-multiplied on the prediction itself
            rows_of_key = part.point_index[local] == part.keys.index(key)
            sl = self.layout.slices[k]
            for c in range(sl.stop - sl.start):
                J[rows_of_key, c, sl.start + c] = 1.0
        return J

    def registered(self, T: np.ndarray, lin: Linearization) -> np.ndarray:
        T = T.copy()
        for a, part in enumerate(self.parts):
            rotations = part.data.rotations if self.measure == "pose" else None
            observed = Observed(part.data.positions, rotations, part.keys, part.point_index)
            start = initial_registration(
                lin.predicted[part.slice], observed, base=True, markers=bool(self.marker_blocks[a])
            )
            T[self.base_blocks[a]] = start.base
            for key, k in self.marker_blocks[a].items():
                T[k] = start.marker(key)
        return T


def information_prior(start: Kit, layout: KitLayout) -> InformationPrior | None:
    """What the start kit's covariance knew of ``layout``'s parameters, or None without one."""
    if start.covariance is None:
        return None
    names, C = start.covariance
    index = {n: k for k, n in enumerate(layout.names)}
    shared = [k for k, n in enumerate(names) if n in index]
    if not shared:
        return None
    lam, V = np.linalg.eigh(C[np.ix_(shared, shared)])
    keep = lam > 1e-12 * max(lam.max(), 1e-300)
    L = (V[:, keep] / np.sqrt(lam[keep])).T
    columns = np.array([index[names[k]] for k in shared])
    return InformationPrior(columns, L, layout.values(start)[columns])


def _sigmas(parts: list[_Rows]) -> np.ndarray:
    out = []
    for part in parts:
        sigma = part.data.position_sigma
        if sigma is None:
            raise InvalidValueError(
                f"assembly {part.assembly.assembly.name!r} has no per-row sigmas while others do; "
                "give them for every assembly or for none"
            )
        out.append(sigma)
    return np.concatenate(out)
