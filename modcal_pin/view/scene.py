"""The scene of the visual check of a calibration, drawn into any meshcat ``Visualizer``.

The scene holds

* the nominal robot, solid, drawn from its own URDF visuals (meshes found through ``package://``,
  boxes, cylinders, spheres; stand-ins where meshes are missing) or, without any, as a stick figure;
* the calibrated robot, solid, in a distinct colour (:mod:`.marks`): the parts the calibration
  moved, placed by the calibrated kinematics with the change exaggerated (:mod:`.posing`; Collada
  colours cannot be overridden in meshcat, so every mesh is sent as the triangles Pinocchio/coal
  read from it); with joint compliances it sags under gravity at the configuration drawn, the sag
  exaggerated alike (:mod:`.sag`);
* the measured points, the predicted ones, and the residual segments from the calibrated (else
  nominal) prediction through the measurement, magnified, coloured by size (:mod:`.data_marks`;
  a compliant calibration predicts at the joint values gravity bent);
* a scale bar one floor-grid square long.

Both robots stand at one configuration (given, a data row, else the row closest to the median,
else the zero configuration clipped to the limits), and a camera frames everything. meshcat's orbit
camera always looks at the world origin, so the drawing is shifted to put the scene centre there; a
floor grid of our own replaces meshcat's (headless Chromium drops its lines that cross the near
plane). A sentinel node is set last. :mod:`.html`, :mod:`.server` and :mod:`.png` show the scene.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)  # meshcat imports zmq's deprecated ioloop
    import meshcat.geometry as mg

if TYPE_CHECKING:
    from meshcat import Visualizer

from ..exceptions import InvalidValueError
from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MeasurementSet
from ..robot.model import KinematicModel
from .data_marks import DataMarks, data_marks
from .framing import FOV_DEG, floor_grid, floor_height, frame_camera, grid_spacing, half_diagonal
from .geometry import Part, sphere_mesh, tube_mesh
from .marks import HIGHLIGHT_RGB, MEASURED_RGB, PREDICTED_RGB, RESIDUAL_RGB, SCALE_RGB, scale_bar
from .options import ViewInfo, ViewOptions
from .posing import PosedRobots, choose_configuration, drawn_row, posed_robots
from .sag import Sag, gravity_sag

ROOT = "modcal"  # everything drawn lives under /meshcat/modcal
SENTINEL = f"/meshcat/{ROOT}/sentinel"  # set last: the scene is complete once it exists
SKELETON_RGB = (0.55, 0.57, 0.60)
GRID_RGB = (0.78, 0.78, 0.80)
GHOST_SHRINK = 0.99  # the calibrated robot's parts, scaled about their centres
_Y_TO_Z = np.array(
    [[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]]
)  # three.js cylinders


# -- the scene: everything computed before anything is drawn --------------------------------------
@dataclass(frozen=True, eq=False)
class Scene:
    """A computed view (from :func:`prepare_scene`): ``info`` says what it shows, :meth:`draw`
    draws it."""

    info: ViewInfo
    parts: list
    nominal_poses: list
    ghost_poses: list | None
    nominal_skeleton: list | None
    ghost_skeleton: list | None
    skeleton_radius: float
    marks: DataMarks
    scale_ends: tuple[np.ndarray, np.ndarray]
    point_radius: float
    grid: np.ndarray
    centre: np.ndarray
    camera_offset: np.ndarray
    near_far: tuple[float, float]
    options: ViewOptions

    def draw(self, vis: Visualizer) -> ViewInfo:
        """Draw into a ``meshcat.Visualizer`` (replacing anything under /meshcat/modcal)."""
        return _draw(vis, self)


def _check_inputs(
    nominal: KinematicModel, calibrated: KinematicModel | None, options: ViewOptions
) -> None:
    if not isinstance(options, ViewOptions):
        raise InvalidValueError(f"options is a {type(options).__name__}; give a ViewOptions")
    if not isinstance(nominal, KinematicModel):
        raise InvalidValueError(
            f"the nominal robot is a {type(nominal).__name__}; give a KinematicModel "
            "(modcal_pin.robot.model.load_model)"
        )
    if calibrated is not None:
        if not isinstance(calibrated, KinematicModel):
            raise InvalidValueError(
                f"the calibrated robot is a {type(calibrated).__name__}; give a KinematicModel"
            )
        if calibrated.joints != nominal.joints:
            raise InvalidValueError(
                f"the calibrated robot's chain joints {list(calibrated.joints)} differ from the "
                f"nominal's {list(nominal.joints)}; they must be the same robot"
            )
    elif options.compliance is not None:
        raise InvalidValueError(
            "compliances belong to a calibrated robot, which bends by them; give the calibrated "
            "robot too (or no compliance)"
        )


def _readings(nominal: KinematicModel, data: MeasurementSet | None) -> np.ndarray | None:
    """The chain-joint values of the data's rows, None without data (data without positions are
    an error: nothing to draw)."""
    if data is None:
        return None
    if not isinstance(data, MeasurementSet):
        raise InvalidValueError(
            f"data is a {type(data).__name__}; give a MeasurementSet (modcal_pin.read_csv)"
        )
    positions = getattr(data, "positions", None)
    if positions is None or np.ndim(positions) != 2 or np.shape(positions)[1] != 3 or not len(data):
        raise InvalidValueError(
            "the measurements hold no measured positions (x, y, z); nothing to draw"
        )
    return data_values(nominal, data)


def prepare_scene(
    nominal: KinematicModel,
    calibrated: KinematicModel | None = None,
    data: MeasurementSet | None = None,
    options: ViewOptions = ViewOptions(),
) -> Scene:
    """Check the input and compute the view (geometry, poses, points, camera) without drawing it."""
    _check_inputs(nominal, calibrated, options)
    readings = _readings(nominal, data)
    values, source = choose_configuration(nominal, readings, options)
    row = drawn_row(nominal, readings, source, options)
    sag = gravity_sag(nominal, data, readings, values, row, options)
    robots = posed_robots(nominal, calibrated, values, options, sag)
    marks = data_marks(
        nominal, calibrated, data, options, robots.points, None if sag is None else sag.bent
    )
    everything = np.vstack([robots.points, marks.points, marks.ends])
    spacing = grid_spacing(everything)
    floor_z = floor_height(robots.parts, robots.nominal_poses, nominal)
    grid = floor_grid(everything, floor_z)  # not framed: may run out of the picture
    scale_ends = scale_bar(everything, spacing, floor_z)
    centre, offset, distance = frame_camera(
        np.vstack([everything, *scale_ends]), options.width / options.height
    )
    return Scene(
        _info(nominal, (values, source), robots, marks, (centre, offset, spacing), sag),
        robots.parts,
        robots.nominal_poses,
        robots.ghost_poses,
        robots.nominal_skeleton,
        robots.ghost_skeleton,
        0.02 * half_diagonal(robots.points),
        marks,
        scale_ends,
        0.006 * half_diagonal(np.vstack([robots.points, marks.points])),
        grid,
        centre,
        offset,
        (max(1e-3, distance / 500), max(100.0, 20 * distance)),
        options,
    )


def _info(
    nominal: KinematicModel,
    drawn: tuple[np.ndarray, str],
    robots: PosedRobots,
    marks: DataMarks,
    framing: tuple[np.ndarray, np.ndarray, float],
    sag: Sag | None,
) -> ViewInfo:
    """What the view shows: the configuration ``drawn`` (values, source), the robots, the marks,
    the camera (``framing``: centre, offset, grid spacing) and the sag."""
    (values, source), (centre, offset, spacing) = drawn, framing
    return ViewInfo(
        joints=nominal.joints,
        configuration=tuple(float(v) for v in values),
        configuration_source=source,
        ghost=robots.ghost_values is not None,
        geometry="urdf" if robots.parts else "skeleton",
        n_points=len(marks.points),
        magnification=marks.magnification,
        exaggeration=robots.exaggeration,
        max_residual_m=marks.max_residual_m,
        camera_position=tuple(float(v) for v in centre + offset),
        camera_target=tuple(float(v) for v in centre),
        missing_meshes=robots.missing,
        rms_nominal_m=marks.rms_nominal_m,
        rms_calibrated_m=marks.rms_calibrated_m,
        residual_bound_m=marks.bound_m if len(marks.points) else None,
        residual_bound_basis=marks.bound_basis,
        residual_counts=marks.counts,
        pose_row=marks.highlight,
        pose_residual_m=marks.highlight_residual_m,
        scale_m=spacing,
        stand_ins=sum("_stand_in_" in p.name for p in robots.parts),
        deflection=() if sag is None else sag.deflections,
        ghost_configuration=None
        if sag is None or robots.ghost_values is None
        else tuple(float(v) for v in robots.ghost_values),
    )


# -- drawing ---------------------------------------------------------------------------------------
def _color(rgb) -> int:
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def _material(rgb, opacity: float = 1.0):
    return mg.MeshPhongMaterial(
        color=_color(rgb), opacity=float(opacity), transparent=opacity < 1.0
    )


def _part_geometry(part: Part):
    if part.kind == "box":
        return mg.Box(list(part.size))
    if part.kind == "sphere":
        return mg.Sphere(part.size[0])
    if part.kind == "cylinder":
        return mg.Cylinder(part.size[1], part.size[0])
    return mg.TriangularMeshGeometry(part.vertices, part.faces)


def shrunk(part: Part, factor: float = GHOST_SHRINK) -> np.ndarray:
    """The scaling (4, 4), in the part's frame, by ``factor`` about the centre of its bounding
    box."""
    centre = (part.corners.min(0) + part.corners.max(0)) / 2
    S = np.diag([factor, factor, factor, 1.0])
    S[:3, 3] = (1 - factor) * centre
    return S


def _draw_robot(node, parts, poses, ghost_rgb=None, opacity=1.0) -> None:
    """Parts at their poses; the calibrated robot (``ghost_rgb``) a hair smaller, so that where its
    surfaces coincide with the nominal ones the nominal shows, without z-fighting stripes."""
    for part, T in zip(parts, poses):
        rgb = part.rgba[:3] if ghost_rgb is None else ghost_rgb
        alpha = part.rgba[3] if ghost_rgb is None else opacity
        child = node[part.name]
        child.set_object(_part_geometry(part), _material(rgb, alpha))
        pose = T if ghost_rgb is None else T @ shrunk(part)
        child.set_transform(pose @ _Y_TO_Z if part.kind == "cylinder" else pose)


def _draw_mesh(node, mesh, rgb, opacity=1.0) -> None:
    vertices, faces = mesh
    if len(faces):
        node.set_object(mg.TriangularMeshGeometry(vertices, faces), _material(rgb, opacity))


def _skeleton_mesh(segments, radius):
    starts, ends = np.array([s[0] for s in segments]), np.array([s[1] for s in segments])
    tv, tf = tube_mesh(starts, ends, radius)
    sv, sf = sphere_mesh(np.unique(np.vstack([starts, ends]), axis=0), 1.6 * radius)
    return np.vstack([tv, sv]), np.vstack([tf, sf + len(tv)])


def _draw_data_marks(root, marks: DataMarks, radius: float) -> None:
    """Measured points, predicted points, residual segments by size class, the highlighted row."""
    if not len(marks.points):
        return
    _draw_mesh(root["points"], sphere_mesh(marks.points, radius), MEASURED_RGB)
    _draw_mesh(root["predicted"], sphere_mesh(marks.predicted, 0.6 * radius), PREDICTED_RGB)
    for k, rgb in enumerate(RESIDUAL_RGB):
        rows = marks.classes == k
        if rows.any():
            _draw_mesh(
                root[f"residuals_{k}"],
                tube_mesh(marks.predicted[rows], marks.ends[rows], 0.35 * radius),
                rgb,
            )
    if marks.highlight is not None:
        row = marks.highlight
        _draw_mesh(
            root["highlight"],
            tube_mesh(marks.predicted[row : row + 1], marks.ends[row : row + 1], 0.8 * radius),
            HIGHLIGHT_RGB,
        )
        _draw_mesh(
            root["highlight_point"],
            sphere_mesh(marks.points[row : row + 1], 1.8 * radius),
            HIGHLIGHT_RGB,
        )


def _draw(vis, plan: Scene) -> ViewInfo:
    _draw_camera(vis, plan)
    vis[f"/meshcat/{ROOT}"].delete()
    root = vis[f"/meshcat/{ROOT}"]
    shift = np.eye(4)
    shift[:3, 3] = -plan.centre
    root.set_transform(shift)
    if plan.options.grid:
        root["grid"].set_object(
            mg.LineSegments(
                mg.PointsGeometry(plan.grid.T.astype(np.float32)),
                mg.LineBasicMaterial(color=_color(GRID_RGB)),
            )
        )
    _draw_robots(root, plan)
    _draw_data_marks(root, plan.marks, plan.point_radius)
    _draw_mesh(
        root["scale"],
        tube_mesh(plan.scale_ends[0][None], plan.scale_ends[1][None], 0.5 * plan.point_radius),
        SCALE_RGB,
    )
    sentinel = vis[SENTINEL]
    sentinel.set_object(mg.Sphere(1e-6), _material((1.0, 1.0, 1.0)))
    sentinel.set_property("visible", False)
    return plan.info


def _draw_camera(vis, plan: Scene) -> None:
    """The scene-wide nodes (background, camera, meshcat's own grid and axes hidden), first, so
    that the sentinel is last in the page too."""
    for key in ("top_color", "bottom_color"):
        vis["/Background"].set_property(key, list(plan.options.background))
    x, y, z = plan.camera_offset
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("fov", FOV_DEG)
    camera.set_property("near", plan.near_far[0])
    camera.set_property("far", plan.near_far[1])
    camera.set_property("position", [float(x), float(z), float(-y)])  # the camera node is y-up
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)


def _draw_robots(root, plan: Scene) -> None:
    """The nominal robot and the ghost: their parts, else their skeletons."""
    options = plan.options
    if not plan.parts:
        _draw_mesh(
            root["nominal"],
            _skeleton_mesh(plan.nominal_skeleton, plan.skeleton_radius),
            SKELETON_RGB,
        )
        if plan.ghost_skeleton is not None:
            _draw_mesh(
                root["ghost"],
                _skeleton_mesh(plan.ghost_skeleton, plan.skeleton_radius),
                options.ghost_color,
                options.ghost_opacity,
            )
        return
    _draw_robot(root["nominal"], plan.parts, plan.nominal_poses)
    if plan.ghost_poses is None:
        return
    # parts the calibration did not move would only hide the nominal ones
    moved = [
        k
        for k, (a, b) in enumerate(zip(plan.nominal_poses, plan.ghost_poses))
        if not np.allclose(a, b, rtol=0.0, atol=1e-9)
    ]
    _draw_robot(
        root["ghost"],
        [plan.parts[k] for k in moved],
        [plan.ghost_poses[k] for k in moved],
        options.ghost_color,
        options.ghost_opacity,
    )


def build_scene(
    vis: Visualizer,
    nominal: KinematicModel,
    calibrated: KinematicModel | None = None,
    data: MeasurementSet | None = None,
    options: ViewOptions = ViewOptions(),
) -> ViewInfo:
    """Draw the view into a ``meshcat.Visualizer`` (replacing anything under /meshcat/modcal)."""
    return prepare_scene(nominal, calibrated, data, options).draw(vis)
