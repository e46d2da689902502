"""An assembly compiled with a kit's instance errors, and whether the kit can predict it.

An assembly is **predictable** from a kit when every combination of instance errors it depends on
was determined by the kit's calibration. Its measured frames move under the kit's free directions
(and under instances or sockets the kit never saw) only through what its own registration (a
6-DoF device frame, fitted when it is mounted) cannot absorb: :func:`predictability` measures that.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..assembly.aim import Assembly
from ..assembly.catalog import Catalog
from ..assembly.compiler import CompiledAssembly, compile_assembly
from ..exceptions import InvalidValueError
from ..measurements.probe import random_configurations
from ..robot.loading import from_urdf_text
from ..robot.spatial import adjoint
from .chain import KitAssembly, urdf_origins
from .kit_file import Kit
from .kit_layout import KitLayout

TYPICAL_ERROR = 1e-3  # m or rad: the size of a manufacturing error along a free direction
MATTERS_M = 5e-5  # m: a free direction matters when a typical error along it moves a measured frame this much


def compile_with_kit(
    assembly: Assembly, catalog: Catalog, kit: Kit
) -> tuple[CompiledAssembly, KitAssembly]:
    """The URDF of ``assembly`` with the instance errors of ``kit`` (a zero kit gives the nominal URDF
    to the bit); every serial's type must agree with the kit's."""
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


@dataclass(frozen=True)
class Predictability:
    """``free``: independent error combinations the kit has not determined that move this
    assembly's measured frames, beyond what its registration absorbs, by more than ``MATTERS_M``
    for a typical error (``TYPICAL_ERROR``, 1 mm or 1 mrad) along them; ``largest_m``: the RMS
    motion [m] of the measured frames' origins for a typical error along the worst of them;
    ``unseen``: instance parameters the kit has no calibration of; ``std_m``: the RMS predicted
    position standard deviation of the measured frames from the kit's covariance [m] (None
    without one)."""

    free: int
    largest_m: float
    unseen: tuple[str, ...]
    std_m: float | None

    @property
    def predictable(self) -> bool:
        return self.free == 0


def predictability(
    kit: Kit, kit_assembly: KitAssembly, n: int = 200, seed: int = 0
) -> Predictability:
    """How well ``kit`` determines ``kit_assembly`` at ``n`` random configurations (a fixed seed)."""
    layout = KitLayout.of([kit_assembly])
    model_values = _configurations(kit_assembly, n, seed)
    rows = []
    for leaf in kit_assembly.leaves:
        J = kit_assembly.jacobian(kit, model_values, leaf, layout.columns)[:, :, : layout.size]
        T = kit_assembly.module_poses(kit, model_values)[leaf]
        registration = adjoint(np.linalg.inv(T))  # a device-frame change, in the leaf frame
        rows.append((_positions(T, J), _positions(T, registration)))
    A = np.vstack([r[0] for r in rows])
    Q, _ = np.linalg.qr(np.vstack([r[1] for r in rows]))
    A = A - Q @ (Q.T @ A)  # what the assembly's own registration cannot absorb
    known = set(kit.identified) | set(kit.std)
    unseen = tuple(name for name in layout.names if name not in known)
    index = {name: k for k, name in enumerate(layout.names)}
    directions = [np.eye(layout.size)[index[name]] for name in unseen]
    for d in kit.free_directions:
        v = np.zeros(layout.size)
        for name, c in d.items():
            if name in index:
                v[index[name]] = c
        if np.any(v):
            directions.append(v)
    free, largest = 0, 0.0
    if directions:
        basis = np.linalg.qr(np.array(directions).T)[0]
        s = (
            TYPICAL_ERROR
            * np.linalg.svd(A @ basis, compute_uv=False)
            / np.sqrt(n * len(kit_assembly.leaves))
        )
        free, largest = int(np.sum(s > MATTERS_M)), float(s.max()) if s.size else 0.0
    std = None
    if kit.covariance is not None:
        names, C = kit.covariance
        shared = [k for k, name in enumerate(names) if name in index]
        cols = [index[names[k]] for k in shared]
        B = A[:, cols]
        variance = np.einsum("ij,jk,ik->i", B, C[np.ix_(shared, shared)], B)
        std = float(np.sqrt(np.maximum(variance, 0.0).sum() / (n * len(kit_assembly.leaves))))
    return Predictability(free, largest, unseen, std)


def _positions(T: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The position rows (3N, n) of local-frame Jacobians ``J`` (N, 6, n), in the base frame."""
    return (T[:, :3, :3] @ J[:, :3, :]).reshape(-1, J.shape[-1])


def _configurations(kit_assembly: KitAssembly, n: int, seed: int) -> np.ndarray:
    """Random joint values (n, J) within the compiled joints' limits."""
    compiled = kit_assembly.compiled
    model = from_urdf_text(compiled.urdf, list(compiled.leaf_frames))
    values = random_configurations(model, n, np.random.default_rng(seed))
    out = np.zeros((n, len(kit_assembly.joint_names)))
    for k, name in enumerate(model.joints):
        out[:, kit_assembly.joint_names.index(name)] = values[:, k]
    return out
