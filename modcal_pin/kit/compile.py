"""An assembly compiled with a kit's instance errors, and whether the kit can predict it.

An assembly is **predictable** from a kit to an accuracy A when the predicted standard deviation
of its measured frames' positions is within A. The prediction is what the assembly's own
registration (a 6-DoF device frame, fitted when it is mounted) cannot absorb of the instance
errors' uncertainty: the kit's covariance for what its calibration determined, the tolerances
(the prior) for its free directions and for instances or sockets it never saw.
:func:`predictability` computes it at random configurations.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..assembly.aim import Assembly
from ..assembly.aim_files import load_assembly
from ..assembly.catalog import Catalog, load_catalog
from ..assembly.compiler import CompiledAssembly, compile_assembly
from ..assembly.timor_compiler import CompiledTimorAssembly
from ..assembly.timor_files import is_timor_assembly, load_timor_assembly, read_assembly_file
from ..assembly.timor_set import is_module_set
from ..engine.error_model import ErrorLayout
from ..engine.priors import Tolerances
from ..exceptions import InvalidValueError, ModcalError
from ..measurements.probe import random_configurations
from ..robot.loading import from_urdf_text
from ..robot.spatial import adjoint
from . import DEFAULT_ACCURACY_M
from .chain import KitAssembly, urdf_origins
from .kit_file import Kit
from .kit_layout import KitLayout
from .timor_chain import TimorKitAssembly, compile_timor_with_kit


def compile_with_kit(
    assembly: Assembly, catalog: Catalog, kit: Kit
) -> tuple[CompiledAssembly, KitAssembly]:
    """The URDF of ``assembly`` with the instance errors of ``kit`` (a zero kit gives the nominal
    URDF to the bit); every serial's type must agree with the kit's."""
    nominal = compile_assembly(assembly, catalog)
    kit_assembly = KitAssembly(nominal, catalog)
    for serial, kind in kit_assembly.types().items():
        known = kit.type_of(serial)
        if known is not None and known != kind:
            raise InvalidValueError(
                f"serial {serial!r} is a {kind} in assembly {assembly.name!r} but a {known} in the "
                "kit; one serial is one physical instance"
            )
    origins = urdf_origins(kit_assembly, kit)
    return (compile_assembly(assembly, catalog, origins) if origins else nominal), kit_assembly


def compile_file_with_kit(
    path: str | os.PathLike, catalog_dir: str | os.PathLike | None, kit: Kit
) -> tuple[CompiledAssembly | CompiledTimorAssembly, KitAssembly | TimorKitAssembly]:
    """An assembly file compiled with ``kit``: an AIM with the URDF-template catalog in
    ``catalog_dir``, or a Timor assembly with its module set (``catalog_dir`` or the sample set
    it names); errors name the file."""
    data = read_assembly_file(path)
    timor = is_timor_assembly(data)
    if not timor and is_module_set(catalog_dir):
        raise InvalidValueError(
            f"{path}: the catalog {catalog_dir} is a Timor module set, so the assembly must be "
            "Timor's (moduleSet, moduleOrder) or the keyed form naming connectors"
        )
    catalog = None if timor else load_catalog(catalog_dir)
    try:
        if catalog is None:
            return compile_timor_with_kit(load_timor_assembly(path, catalog_dir), kit)
        return compile_with_kit(load_assembly(path), catalog, kit)
    except ModcalError as err:
        message = str(err)
        prefix = str(path)
        raise type(err)(message if message.startswith(prefix) else f"{prefix}: {message}") from None


@dataclass(frozen=True)
class Source:
    """One source of an assembly's predicted uncertainty: ``what`` ("calibrated": the kit's
    covariance; "free": a direction the kit's data could not see; "unseen": a parameter it never
    measured), its ``names`` (the largest parameters of the direction) and its share of the
    predicted variance (``std_m``: the standard deviation it alone gives [m])."""

    what: str
    names: tuple[str, ...]
    std_m: float

    def text(self) -> str:
        if self.what == "calibrated":
            return f"{self.std_m * 1e3:.3g} mm from what the kit calibrated"
        kind = "free direction" if self.what == "free" else "never measured"
        return f"{self.std_m * 1e3:.3g} mm from {', '.join(self.names)} ({kind})"


@dataclass(frozen=True)
class Predictability:
    """``std_m``: the predicted position standard deviation of the assembly's measured frames
    (RMS over random configurations of the norm over the axes) [m], once its own device frame is
    fitted; ``sources``: where it comes from, largest first; ``unseen``: instance parameters the
    kit has no calibration of."""

    std_m: float
    sources: tuple[Source, ...]
    unseen: tuple[str, ...]

    def predictable(self, accuracy_m: float = DEFAULT_ACCURACY_M) -> bool:
        return self.std_m <= accuracy_m


def predictability(
    kit: Kit,
    kit_assembly: KitAssembly | TimorKitAssembly,
    tolerances: Tolerances,
    n: int = 200,
    seed: int = 0,
    known_marker: bool = True,
) -> Predictability:
    """How well ``kit`` predicts ``kit_assembly`` at ``n`` random configurations (a fixed seed);
    ``tolerances`` are the prior of what the kit does not know (their default for every
    instance parameter). With ``known_marker=False`` the assembly will be measured through a
    marker at an unknown offset on each measured frame, fitted with its device frame: what that
    offset absorbs (a constant translation in each measured frame) is not counted either."""
    layout = KitLayout.of([kit_assembly])
    values = _configurations(kit_assembly, n, seed)
    A = _unabsorbed(kit, kit_assembly, layout, values, known_marker)
    rows = n * len(kit_assembly.leaves)
    prior = _prior_std(layout, tolerances)
    index = {name: k for k, name in enumerate(layout.names)}
    known = set(kit.std) | set(kit.identified)
    unseen = tuple(name for name in layout.names if name not in known)
    sources = []
    if kit.covariance is not None:
        names, C = kit.covariance
        shared = [k for k, name in enumerate(names) if name in index]
        B = A[:, [index[names[k]] for k in shared]]
        variance = np.einsum("ij,jk,ik->", B, C[np.ix_(shared, shared)], B) / rows
        sources.append(Source("calibrated", (), float(np.sqrt(max(variance, 0.0)))))
    for name in unseen:
        k = index[name]
        sources.append(
            Source("unseen", (name,), float(prior[k] * np.linalg.norm(A[:, k]) / np.sqrt(rows)))
        )
    free = _free_matrix(kit, layout)
    if free.size:  # the prior along the free directions: N (N P^2 N^T) N^T
        F = A @ free.T  # (rows, directions): how each moves the measured frames
        C = (free * prior) @ (free * prior).T
        variance = float(np.einsum("ij,jk,ik->", F, C, F)) / rows
        singles = np.sqrt(np.maximum(np.diag(C), 0.0)) * np.linalg.norm(F, axis=0) / np.sqrt(rows)
        scale = np.sqrt(variance / max(float(np.sum(singles**2)), 1e-300))
        for d, single in zip(free, singles):  # each direction's share, scaled to add up
            biggest = tuple(layout.names[k] for k in np.argsort(-np.abs(d))[:3])
            sources.append(Source("free", biggest, float(single * scale)))
    sources.sort(key=lambda source: -source.std_m)
    total = float(np.sqrt(sum(source.std_m**2 for source in sources)))
    return Predictability(total, tuple(sources), unseen)


def _free_matrix(kit: Kit, layout: KitLayout) -> np.ndarray:
    """The kit's free directions on ``layout``'s parameters (rows, re-orthonormalised there)."""
    rows = [[d.get(name, 0.0) for name in layout.names] for d in kit.free_directions]
    M = np.array(rows, dtype=float).reshape(-1, layout.size)
    M = M[np.linalg.norm(M, axis=1) > 1e-9]
    if not M.size:
        return M
    _, s, Vt = np.linalg.svd(M, full_matrices=False)
    return Vt[s > 1e-6 * s.max()]


def _prior_std(layout: KitLayout, tolerances: Tolerances) -> np.ndarray:
    """The tolerance of every instance parameter [m or rad]."""
    blocks = ErrorLayout(layout.error_blocks(set()))
    return tolerances.std(blocks)


def _unabsorbed(
    kit: Kit,
    kit_assembly: KitAssembly | TimorKitAssembly,
    layout: KitLayout,
    values: np.ndarray,
    known_marker: bool = True,
) -> np.ndarray:
    """The measured frames' position rows (3 n leaves, n params) of the instance parameters, less
    what the assembly's own device frame (and, unless ``known_marker``, each frame's marker
    offset) absorbs."""
    rows = []
    leaves = kit_assembly.leaves
    for k, leaf in enumerate(leaves):
        J = kit_assembly.jacobian(kit, values, leaf, layout.columns)[:, :, : layout.size]
        T = kit_assembly.module_poses(kit, values)[leaf]
        absorbed = [adjoint(np.linalg.inv(T))]  # a device-frame change, in the leaf frame
        if not known_marker:  # the marker's translation in this leaf's frame, its own columns
            marker = np.zeros((len(T), 6, 3 * len(leaves)))
            marker[:, :3, 3 * k : 3 * k + 3] = np.eye(3)
            absorbed.append(marker)
        rows.append((_positions(T, J), _positions(T, np.concatenate(absorbed, axis=2))))
    A = np.vstack([r[0] for r in rows])
    Q, _ = np.linalg.qr(np.vstack([r[1] for r in rows]))
    return A - Q @ (Q.T @ A)


def _positions(T: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The position rows (3N, n) of local-frame Jacobians ``J`` (N, 6, n), in the base frame."""
    return (T[:, :3, :3] @ J[:, :3, :]).reshape(-1, J.shape[-1])


def _configurations(kit_assembly: KitAssembly | TimorKitAssembly, n: int, seed: int) -> np.ndarray:
    """Random joint values (n, J) within the compiled joints' limits."""
    compiled = kit_assembly.compiled
    model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
    values = random_configurations(model, n, np.random.default_rng(seed))
    out = np.zeros((n, len(kit_assembly.joint_names)))
    for k, name in enumerate(model.joints):
        out[:, kit_assembly.joint_names.index(name)] = values[:, k]
    return out
