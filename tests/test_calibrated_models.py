"""apply_calibration with geometry: the user's collision and visual GeometryModels move with the
calibrated pin.Model as the calibrated URDF would place them; applying loads no solver."""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import arm, perturbed

import modcal_pin
from modcal_pin import Calibration, InvalidValueError, apply_calibration
from modcal_pin.output.calibration import calibration_between
from modcal_pin.output.export import export_urdf
from modcal_pin.robot.loading import example_robot_data_urdf
from modcal_pin.robot.spatial import rpy_to_matrix

TOLERANCE = 1e-12
KINDS = (pin.GeometryType.COLLISION, pin.GeometryType.VISUAL)


def arm_urdf(mount_xyz: str, mount_rpy: str, shoulder_z: str) -> str:
    """A revolute arm whose bracket and tool hang on fixed joints, with visual and collision
    geometry on every link (offset in each link's frame, so a misplaced object shows)."""
    return f"""<robot name="bracket_arm">
  <link name="base"><visual><origin xyz="0 0 0.05"/><geometry><box size="0.1 0.1 0.1"/></geometry>
    </visual></link>
  <link name="upper">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.02" length="0.4"/></geometry>
    </visual>
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.02" length="0.4"/>
    </geometry></collision></link>
  <link name="bracket">
    <visual><origin xyz="0.01 0 0" rpy="0 0.3 0"/><geometry><box size="0.05 0.05 0.05"/>
    </geometry></visual>
    <collision><origin xyz="0.02 0.01 0"/><geometry><sphere radius="0.03"/></geometry>
    </collision></link>
  <link name="tool"><visual><origin xyz="0 0 0.03"/><geometry><sphere radius="0.01"/></geometry>
    </visual><collision><origin xyz="0 0.01 0.03"/><geometry><sphere radius="0.01"/></geometry>
    </collision></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 {shoulder_z}"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="mount" type="fixed"><parent link="upper"/><child link="bracket"/>
    <origin xyz="{mount_xyz}" rpy="{mount_rpy}"/></joint>
  <joint name="tip" type="fixed"><parent link="bracket"/><child link="tool"/>
    <origin xyz="0 0 0.05"/></joint>
</robot>"""


def origin(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rpy_to_matrix(np.array(rpy, dtype=float)), xyz
    return T


def models_of(urdf: str) -> tuple:
    model = pin.buildModelFromXML(urdf)
    return (model, *(pin.buildGeomFromUrdfString(model, urdf, kind) for kind in KINDS))


def world_placements(model: pin.Model, geometry: pin.GeometryModel, q: np.ndarray) -> np.ndarray:
    """Every geometry object's world pose (oMg) at configuration q, stacked (n, 4, 4)."""
    data, geometry_data = model.createData(), geometry.createData()
    pin.updateGeometryPlacements(model, data, geometry, geometry_data, q)
    return np.array([M.homogeneous for M in geometry_data.oMg])


def largest_difference(a: tuple, b: tuple, seed: int = 0) -> float:
    """Largest difference of any geometry object's world pose between models ``a`` and ``b``
    (each ``(model, *geometry_models)``) at random configurations."""
    pin.seed(seed)
    worst = 0.0
    for _ in range(10):
        q = pin.randomConfiguration(a[0])
        for geometry_a, geometry_b in zip(a[1:], b[1:]):
            assert [g.name for g in geometry_a.geometryObjects] == [
                g.name for g in geometry_b.geometryObjects
            ]
            difference = world_placements(a[0], geometry_a, q) - world_placements(
                b[0], geometry_b, q
            )
            worst = max(worst, float(np.abs(difference).max()))
    return worst


def test_geometry_on_a_moved_fixed_joint_moves_as_in_the_calibrated_urdf():
    nominal = models_of(arm_urdf("0 0 0.4", "0.1 0 0", "0.1"))
    calibrated_urdf = models_of(arm_urdf("0.003 -0.002 0.401", "0.1 0.004 -0.006", "0.1005"))
    calibration = Calibration(
        {
            "mount": origin([0.003, -0.002, 0.401], [0.1, 0.004, -0.006]),
            "shoulder": origin([0.0, 0.0, 0.1005], [0.0, 0.0, 0.0]),
        }
    )
    before = [[g.placement.homogeneous.copy() for g in m.geometryObjects] for m in nominal[1:]]
    applied = apply_calibration(nominal[0], calibration, geometry_models=nominal[1:])
    assert len(applied) == 3 and all(isinstance(g, pin.GeometryModel) for g in applied[1:])
    assert largest_difference(nominal, calibrated_urdf) > 1e-3  # the change shows
    assert largest_difference(applied, calibrated_urdf) < TOLERANCE
    after = [[g.placement.homogeneous for g in m.geometryObjects] for m in nominal[1:]]
    assert all(np.array_equal(x, y) for a, b in zip(before, after) for x, y in zip(a, b))
    # only the bracket's and the tool's geometry (past the moved fixed joint) change placement
    for moved, given in zip(applied[1:], nominal[1:]):
        changed = {
            g.name
            for g, h in zip(moved.geometryObjects, given.geometryObjects)
            if not np.array_equal(g.placement.homogeneous, h.placement.homogeneous)
        }
        assert {name.rsplit("_", 1)[0] for name in changed} == {"bracket", "tool"}


@pytest.mark.parametrize("robot", ["panda", "tiago_no_hand"])
def test_a_robots_meshes_follow_its_calibration(robot):
    model = arm(robot)
    truth, layout = perturbed(model, seed=4)  # the fixed tool and mount joints are calibrated too
    assert any(b.kind == "fixed" for b in layout.blocks)
    path, package_dirs = example_robot_data_urdf(robot)
    dirs = [str(d) for d in package_dirs]
    nominal = pin.buildModelsFromUrdf(str(path), package_dirs=dirs)
    text = export_urdf(model, truth, layout)
    calibrated = pin.buildModelFromXML(text)
    calibrated_urdf = (
        calibrated,
        *(pin.buildGeomFromUrdfString(calibrated, text, kind, package_dirs=dirs) for kind in KINDS),
    )
    applied = apply_calibration(
        nominal[0], calibration_between(model, truth, layout), geometry_models=nominal[1:]
    )
    assert largest_difference(nominal, calibrated_urdf) > 1e-4
    assert largest_difference(applied, calibrated_urdf) < TOLERANCE


def test_geometry_models_are_checked():
    model, collision, visual = models_of(arm_urdf("0 0 0.4", "0 0 0", "0.1"))
    calibration = Calibration({"mount": origin([0.0, 0.0, 0.41], [0.0, 0.0, 0.0])})
    assert isinstance(apply_calibration(model, calibration), pin.Model)  # no geometry: a model
    with pytest.raises(InvalidValueError, match="sequence of pinocchio.GeometryModel"):
        apply_calibration(model, calibration, geometry_models=visual)
    with pytest.raises(InvalidValueError, match=r"geometry_models\[1\] must be"):
        apply_calibration(model, calibration, geometry_models=[visual, "collision.stl"])
    universe_only = pin.Model()  # the visual model belongs to another robot
    with pytest.raises(InvalidValueError, match=r"'upper_0'.*pin.buildModelsFromUrdf"):
        apply_calibration(universe_only, Calibration({}), geometry_models=[visual])


def test_applying_a_calibration_loads_no_solver(tmp_path):
    """In a fresh interpreter: the public import and applying itself load no engine module but the
    error and compliance models (the solver stack is for fitting, not for a robot's run-time
    code)."""
    script = f"""
import sys
import numpy as np
import pinocchio as pin
from modcal_pin import Calibration, apply_calibration
T = np.eye(4)
T[2, 3] = 0.41
urdf = {arm_urdf("0 0 0.4", "0 0 0", "0.1")!r}
model = pin.buildModelFromXML(urdf)
visual = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
applied, moved = apply_calibration(model, Calibration({{"mount": T}}), geometry_models=[visual])
assert abs(applied.frames[applied.getFrameId("bracket")].placement.translation[2] - 0.41) < 1e-15
print(" ".join(sorted(m for m in sys.modules if m.startswith("modcal_pin"))))
"""
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    loaded = set(done.stdout.split())
    assert "modcal_pin.output.calibrated_models" in loaded
    engine = {m for m in loaded if m.startswith("modcal_pin.engine.")}
    assert engine == {  # the error model, and the compliance model a calibration may carry
        "modcal_pin.engine.error_model",
        "modcal_pin.engine.error_geometry",
        "modcal_pin.engine.compliance",
    }, engine
    assert not {
        m for m in loaded if m.split(".")[1:2] in (["planning"], ["kit"], ["view"], ["cli"])
    }


def test_the_package_names_and_their_homes_agree():
    """``modcal_pin/__init__.py`` lists each public name three times (type checkers' imports, the
    lazy table, ``__all__``): the three agree and each home defines its name."""
    tree = ast.parse(Path(modcal_pin.__file__).read_text())
    typed = {
        alias.name: node.module
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.level == 1
        for alias in node.names
    }
    assert typed == modcal_pin._HOMES
    assert set(modcal_pin.__all__) == set(typed)
