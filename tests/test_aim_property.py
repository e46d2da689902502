"""Property: random valid serial and tree AIMs compile to models whose Pinocchio FK equals an
independent numpy product of the dyads, T_0n = prod T(0) expm(hat(s) q), along each branch."""

from __future__ import annotations

import numpy as np
import scipy.linalg
from aim_forms import assembly_mapping
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from modcal_pin.assembly.aim_files import load_assembly
from modcal_pin.assembly.catalog import FACES, load_catalog
from modcal_pin.assembly.compiler import compile_assembly
from modcal_pin.robot.loading import from_urdf_text

CATALOG = load_catalog()
TYPES = sorted(CATALOG.modules)
SUFFIX = {
    ("large", "large"): "1",
    ("large", "small"): "2",
    ("small", "large"): "2",
    ("small", "small"): "3",
}


def port(face: str, orientation: str) -> str:
    return f"({face.lstrip('+')},{orientation.lstrip('+')})"


@st.composite
def assemblies(draw, serial: bool):
    """A random valid AIM mapping (matrix form), rows and columns shuffled (row 0 stays the base)."""
    n = draw(st.integers(1, 7))
    types = [draw(st.sampled_from(TYPES)) for _ in range(n)]
    free = [list(FACES) for _ in range(n)]
    edges = []  # (parent, child, parent face, child face, connector)
    for child in range(1, n):
        parent = (
            child - 1 if serial else draw(st.sampled_from([i for i in range(child) if free[i]]))
        )
        # favour joints: drive from the parent's actuated socket, or from the child's (mounted backwards)
        drive = draw(st.sampled_from(["parent", "child", "any"]))
        actuated = [
            [f for f in free[i] if CATALOG.modules[types[i]].socket(f).actuated]
            for i in (parent, child)
        ]
        fixed_c = [f for f in free[child] if not CATALOG.modules[types[child]].socket(f).actuated]
        if drive == "parent" and actuated[0]:
            face_p, face_c = actuated[0][0], draw(st.sampled_from(fixed_c))
        elif drive == "child" and actuated[1]:
            fixed_p = [
                f for f in free[parent] if not CATALOG.modules[types[parent]].socket(f).actuated
            ]
            face_p, face_c = draw(st.sampled_from(fixed_p)), actuated[1][0]
        else:
            face_p = draw(st.sampled_from(free[parent]))
            actuated_p = CATALOG.modules[types[parent]].socket(face_p).actuated
            face_c = draw(st.sampled_from(fixed_c if actuated_p else free[child]))
        actuated_p = CATALOG.modules[types[parent]].socket(face_p).actuated
        actuated_c = CATALOG.modules[types[child]].socket(face_c).actuated
        kind = {"revolute": "r", "prismatic": "p", None: "v"}[actuated_p or actuated_c]
        sizes = (CATALOG.modules[types[parent]].size, CATALOG.modules[types[child]].size)
        free[parent].remove(face_p)
        free[child].remove(face_c)
        orient = [
            draw(st.sampled_from([f for f in FACES if f[1] != face[1]]))
            for face in (face_p, face_c)
        ]
        edges.append(
            (
                parent,
                child,
                port(face_p, orient[0]),
                port(face_c, orient[1]),
                f"J{kind}{SUFFIX[sizes]}",
            )
        )
    rows = [0] + draw(st.permutations(range(1, n)))
    columns = draw(st.permutations(range(len(edges))))
    row_of = {module: r for r, module in enumerate(rows)}
    aim = [[0] * len(edges) for _ in range(n)]
    joints = [None] * len(edges)
    for k, (parent, child, port_p, port_c, connector) in enumerate(edges):
        column = columns.index(k)
        aim[row_of[parent]][column], aim[row_of[child]][column] = port_p, port_c
        joints[column] = connector
    return {"name": "random", "links": [types[m] for m in rows], "joints": joints, "aim": aim}


def product_fk(compiled, q: dict, leaf: str) -> np.ndarray:
    """World pose of a leaf module by matrix products of the dyads from the base (scipy expm)."""
    by_child = {d.child: d for d in compiled.dyads}
    chain, link = [], leaf
    while link in by_child:
        chain.append(by_child[link])
        link = by_child[link].parent
    T = np.eye(4)
    for dyad in reversed(chain):
        hat = np.zeros((4, 4))
        v, w = dyad.twist[:3], dyad.twist[3:]
        hat[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
        hat[:3, 3] = v
        T = T @ dyad.T0 @ scipy.linalg.expm(hat * q.get(dyad.name, 0.0))
    return T


def check(mapping, seed: int) -> None:
    assembly = load_assembly(mapping)
    assert load_assembly(assembly_mapping(assembly, "keyed")) == assembly
    compiled = compile_assembly(assembly, CATALOG)
    assert len(compiled.leaf_frames) == len(assembly.leaves)
    model = from_urdf_text(compiled.urdf, compiled.leaf_frames)
    assert set(model.joints) == set(compiled.movable_joints)
    rng = np.random.default_rng(seed)
    lo, hi = model.joint_limits()
    values = rng.uniform(lo, hi, size=(3, model.n_joints))
    for frame, leaf in zip(compiled.leaf_frames, (assembly.modules[i] for i in assembly.leaves)):
        poses = model.frame_placements(values, frame)
        for row, T in zip(values, poses):
            expected = product_fk(compiled, dict(zip(model.joints, row)), leaf)
            assert np.abs(T - expected).max() < 1e-12


SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(mapping=assemblies(serial=True), seed=st.integers(0, 2**32 - 1))
def test_random_serial_assemblies(mapping, seed):
    check(mapping, seed)


@SETTINGS
@given(mapping=assemblies(serial=False), seed=st.integers(0, 2**32 - 1))
def test_random_tree_assemblies(mapping, seed):
    check(mapping, seed)
