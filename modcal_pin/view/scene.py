"""The scene of the visual check of a calibration, drawn into any meshcat ``Visualizer``.

The scene holds

* the nominal robot, solid, drawn from its own URDF visuals (meshes found through ``package://``,
  boxes, cylinders, spheres) or, without any, as a stick figure of its joints;
* the calibrated robot as a translucent ghost in a distinct colour: the same geometry placed by the
  calibrated kinematics (Collada colours cannot be overridden in meshcat, so every mesh is sent as
  the triangles Pinocchio/coal read from it, already scaled);
* the measured points (spheres) and the residual segments from the calibrated (else nominal)
  prediction through the measurement, magnified by a reported factor;

both robots at one configuration (given, else the data row closest to the median, else the zero
configuration clipped to the limits), and a camera that frames everything. meshcat's orbit camera
always looks at the world origin, so the drawing is shifted to put the scene centre there; a floor
grid of our own replaces meshcat's (headless Chromium drops its lines that cross the near plane). A
sentinel node is set last. :mod:`.html`, :mod:`.server` and :mod:`.png` show the scene: HTML file, live server, PNG.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)   # meshcat imports zmq's deprecated ioloop
    import meshcat.geometry as mg

from ..exceptions import InvalidValueError
from ..joint_values import data_values
from ..measurements import MeasurementSet
from ..model import KinematicModel
from ..registration import Registration
from .framing import FOV_DEG, floor_grid, floor_height, frame_camera, half_diagonal, nice_floor
from .geometry import Part, part_poses, robot_parts, skeleton, sphere_mesh, tube_mesh
from .options import ViewInfo, ViewOptions

log = logging.getLogger(__name__)

ROOT = "modcal"                      # everything drawn lives under /meshcat/modcal
SENTINEL = f"/meshcat/{ROOT}/sentinel"  # set last: the scene is complete once it exists
POINT_RGB = (0.10, 0.35, 0.95)
RESIDUAL_RGB = (0.90, 0.10, 0.10)
SKELETON_RGB = (0.55, 0.57, 0.60)
GRID_RGB = (0.78, 0.78, 0.80)
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])  # three.js cylinders


# -- the scene: everything computed before anything is drawn --------------------------------------
@dataclass(frozen=True, eq=False)
class Scene:
    """A computed view (from :func:`prepare_scene`): ``info`` says what it shows, :meth:`draw` draws it."""

    info: ViewInfo
    parts: list
    nominal_poses: list
    ghost_poses: list | None
    nominal_skeleton: list | None
    ghost_skeleton: list | None
    skeleton_radius: float
    points: np.ndarray
    residual_starts: np.ndarray
    residual_ends: np.ndarray
    point_radius: float
    grid: np.ndarray
    centre: np.ndarray
    camera_offset: np.ndarray
    near_far: tuple[float, float]
    options: ViewOptions

    def draw(self, vis) -> ViewInfo:
        """Draw into a ``meshcat.Visualizer`` (replacing anything under /meshcat/modcal)."""
        return _draw(vis, self)


def _check_models(nominal, calibrated) -> None:
    if not isinstance(nominal, KinematicModel):
        raise InvalidValueError(f"the nominal robot is a {type(nominal).__name__}; give a KinematicModel "
                                "(modcal_pin.model.load_model)")
    if calibrated is not None:
        if not isinstance(calibrated, KinematicModel):
            raise InvalidValueError(f"the calibrated robot is a {type(calibrated).__name__}; give a KinematicModel")
        if calibrated.joints != nominal.joints:
            raise InvalidValueError(f"the calibrated robot's chain joints {list(calibrated.joints)} differ from the "
                                    f"nominal's {list(nominal.joints)}; they must be the same robot")


def _choose_configuration(model: KinematicModel, data_values: np.ndarray | None, options: ViewOptions):
    if options.configuration is not None:
        values = np.asarray(options.configuration)
        if values.shape != (model.n_joints,):
            raise InvalidValueError(f"configuration has {values.size} values; the robot has {model.n_joints} chain "
                                    f"joints {list(model.joints)} (rad or m, in that order)")
        lo, hi = model.joint_limits()
        outside = [name for name, v, a, b in zip(model.joints, values, lo, hi) if not a <= v <= b]
        if outside:
            log.warning("the view's configuration is outside the joint limits of %s", ", ".join(outside))
        return values, "given"
    lo, hi = model.joint_limits()
    if data_values is not None:
        span = np.where(np.isfinite(hi - lo) & (hi - lo > 0), hi - lo, 1.0)
        distance = np.abs((data_values - np.median(data_values, axis=0)) / span).sum(axis=1)
        return data_values[int(np.argmin(distance))].copy(), "data"
    values = np.clip(np.zeros(model.n_joints), np.where(np.isfinite(lo), lo, -np.inf),
                     np.where(np.isfinite(hi), hi, np.inf))
    return values, "zero"


def _exaggerated(nominal: KinematicModel, calibrated: KinematicModel, factor: float) -> KinematicModel:
    """The nominal robot with the calibration's change of each joint and frame placement scaled by
    ``factor``: ``M_nom Exp(factor log(M_nom^-1 M_cal))``."""
    if factor == 1.0:
        return calibrated
    a, b = nominal.pinocchio_model(), calibrated.pinocchio_model()
    out = a.copy()
    for j in range(1, a.njoints):
        out.jointPlacements[j] = a.jointPlacements[j] * pin.exp6(
            factor * pin.log6(a.jointPlacements[j].actInv(b.jointPlacements[j])))
    for f in range(len(a.frames)):
        out.frames[f].placement = a.frames[f].placement * pin.exp6(
            factor * pin.log6(a.frames[f].placement.actInv(b.frames[f].placement)))
    return nominal.with_pinocchio_model(out)


def _exaggeration(parts, nominal, calibrated, values, nominal_poses, nominal_skeleton, options) -> float:
    """The ghost's exaggeration: as given, else 1, 2, 5 x 10^k so its largest displacement is ~8 % of the robot."""
    if options.exaggeration is not None:
        return float(options.exaggeration)
    if not calibrated.rigid:
        return 1.0
    if parts:
        ghost_poses = part_poses(parts, calibrated, values, "calibrated")
        corners = [[(T[:3, :3] @ p.corners.T).T + T[:3, 3] for p, T in zip(parts, poses)]
                   for poses in (nominal_poses, ghost_poses)]
        before, after = np.vstack(corners[0]), np.vstack(corners[1])
    else:
        before = np.vstack([np.array(s) for s in nominal_skeleton])
        after = np.vstack([np.array(s) for s in skeleton(calibrated, values)])
    moved = float(np.max(np.linalg.norm(after - before, axis=1)))
    if moved <= 0.0:
        return 1.0
    return nice_floor(max(1.0, 0.08 * half_diagonal(before) / moved))


def _measured_and_predicted(predictor: KinematicModel, data: MeasurementSet, registration: Registration | None):
    """Measured points and their predictions (N, 3), both in the robot's root frame."""
    poses = predictor.frame_placements(data_values(predictor, data), data.frame_index_for(predictor.frames))
    points = np.array(data.positions, dtype=float)
    if registration is None:
        return points, poses[:, :3, 3]
    to_root = np.linalg.inv(registration.base)
    keys, point_index = data.point_keys(predictor.frames)
    markers = registration.markers[registration.index_of(keys)[point_index]]
    return points @ to_root[:3, :3].T + to_root[:3, 3], (poses @ markers)[:, :3, 3]


def _residual_arrows(predictor: KinematicModel, data: MeasurementSet | None, options: ViewOptions,
                     robot_points: np.ndarray):
    """Measured points (N, 3), residual arrows from the predictions (starts, ends), the residual
    magnification and the largest residual [m] (None without data)."""
    if data is None:
        empty = np.zeros((0, 3))
        return empty, empty, empty, 1.0, None
    points, predicted = _measured_and_predicted(predictor, data, options.registration)
    residuals = points - predicted
    max_residual = float(np.max(np.linalg.norm(residuals, axis=1)))
    size = half_diagonal(np.vstack([robot_points, points]))
    magnification = 1.0
    if options.magnification is not None:
        magnification = float(options.magnification)
    elif max_residual > 0:
        magnification = nice_floor(max(1.0, 0.1 * size / max_residual))
    return points, predicted, predicted + magnification * residuals, magnification, max_residual


def prepare_scene(nominal: KinematicModel, calibrated: KinematicModel | None = None,
                  data: MeasurementSet | None = None, options: ViewOptions = ViewOptions()) -> Scene:
    """Check the input and compute the view (geometry, poses, points, camera) without drawing it."""
    _check_models(nominal, calibrated)
    if not isinstance(options, ViewOptions):
        raise InvalidValueError(f"options is a {type(options).__name__}; give a ViewOptions")
    readings = None
    if data is not None:
        if not isinstance(data, MeasurementSet):
            raise InvalidValueError(f"data is a {type(data).__name__}; give a MeasurementSet "
                                    "(modcal_pin.read_csv)")
        positions = getattr(data, "positions", None)
        if positions is None or np.ndim(positions) != 2 or np.shape(positions)[1] != 3 or len(data) == 0:
            raise InvalidValueError("the measurements hold no measured positions (x, y, z); nothing to draw")
        readings = data_values(nominal, data)
    values, source = _choose_configuration(nominal, readings, options)

    parts, missing = robot_parts(nominal)
    nominal_poses = part_poses(parts, nominal, values, "nominal") if parts else []
    nominal_skeleton = None if parts else skeleton(nominal, values)
    exaggeration = 1.0
    ghost_poses = ghost_skeleton = None
    if calibrated is not None:
        exaggeration = _exaggeration(parts, nominal, calibrated, values, nominal_poses, nominal_skeleton, options)
        ghost = _exaggerated(nominal, calibrated, exaggeration)
        ghost_poses = part_poses(parts, ghost, values, "calibrated") if parts else None
        ghost_skeleton = None if parts else skeleton(ghost, values)

    pieces = [(T[:3, :3] @ p.corners.T).T + T[:3, 3]
              for poses in (nominal_poses, ghost_poses or []) for p, T in zip(parts, poses)]
    for segments in (nominal_skeleton, ghost_skeleton):
        pieces += [np.array(s) for s in segments or []]
    robot_points = np.vstack(pieces)
    skeleton_radius = 0.02 * half_diagonal(robot_points)
    points, starts, ends, magnification, max_residual = _residual_arrows(
        calibrated if calibrated is not None else nominal, data, options, robot_points)
    everything = np.vstack([robot_points, points, ends])
    # not framed: may run out of the picture
    grid = floor_grid(everything, floor_height(parts, nominal_poses, nominal))
    centre, offset, distance = frame_camera(everything, options.width / options.height)
    info = ViewInfo(
        joints=nominal.joints, configuration=tuple(float(v) for v in values), configuration_source=source,
        ghost=calibrated is not None, geometry="urdf" if parts else "skeleton", n_points=len(points),
        magnification=magnification, exaggeration=exaggeration, max_residual_m=max_residual,
        camera_position=tuple(float(v) for v in centre + offset), camera_target=tuple(float(v) for v in centre),
        missing_meshes=missing)
    return Scene(info, parts, nominal_poses, ghost_poses, nominal_skeleton, ghost_skeleton, skeleton_radius,
                 points, starts, ends, 0.006 * half_diagonal(np.vstack([robot_points, points])), grid, centre, offset,
                 (max(1e-3, distance / 500), max(100.0, 20 * distance)), options)


# -- drawing -----------------------------------------------------------------------------------------
def _color(rgb) -> int:
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def _material(rgb, opacity: float = 1.0):
    return mg.MeshPhongMaterial(color=_color(rgb), opacity=float(opacity), transparent=opacity < 1.0)


def _part_geometry(part: Part):
    if part.kind == "box":
        return mg.Box(list(part.size))
    if part.kind == "sphere":
        return mg.Sphere(part.size[0])
    if part.kind == "cylinder":
        return mg.Cylinder(part.size[1], part.size[0])
    return mg.TriangularMeshGeometry(part.vertices, part.faces)


def _draw_robot(node, parts, poses, ghost_rgb=None, opacity=1.0) -> None:
    for part, T in zip(parts, poses):
        rgb = part.rgba[:3] if ghost_rgb is None else ghost_rgb
        alpha = part.rgba[3] if ghost_rgb is None else opacity
        child = node[part.name]
        child.set_object(_part_geometry(part), _material(rgb, alpha))
        child.set_transform(T @ _Y_TO_Z if part.kind == "cylinder" else T)


def _draw_mesh(node, mesh, rgb, opacity=1.0) -> None:
    vertices, faces = mesh
    if len(faces):
        node.set_object(mg.TriangularMeshGeometry(vertices, faces), _material(rgb, opacity))


def _skeleton_mesh(segments, radius):
    starts, ends = np.array([s[0] for s in segments]), np.array([s[1] for s in segments])
    tv, tf = tube_mesh(starts, ends, radius)
    sv, sf = sphere_mesh(np.unique(np.vstack([starts, ends]), axis=0), 1.6 * radius)
    return np.vstack([tv, sv]), np.vstack([tf, sf + len(tv)])


def _draw(vis, plan: Scene) -> ViewInfo:
    options = plan.options
    shift = np.eye(4)
    shift[:3, 3] = -plan.centre
    for key in ("top_color", "bottom_color"):   # scene-wide nodes first, so the sentinel is last in the page too
        vis["/Background"].set_property(key, list(options.background))
    x, y, z = plan.camera_offset
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("fov", FOV_DEG)
    camera.set_property("near", plan.near_far[0])
    camera.set_property("far", plan.near_far[1])
    camera.set_property("position", [float(x), float(z), float(-y)])   # the camera node is y-up
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis[f"/meshcat/{ROOT}"].delete()
    root = vis[f"/meshcat/{ROOT}"]
    root.set_transform(shift)
    if options.grid:
        root["grid"].set_object(mg.LineSegments(mg.PointsGeometry(plan.grid.T.astype(np.float32)),
                                                mg.LineBasicMaterial(color=_color(GRID_RGB))))
    if plan.parts:
        _draw_robot(root["nominal"], plan.parts, plan.nominal_poses)
        if plan.ghost_poses is not None:
            _draw_robot(root["ghost"], plan.parts, plan.ghost_poses, options.ghost_color, options.ghost_opacity)
    else:
        _draw_mesh(root["nominal"], _skeleton_mesh(plan.nominal_skeleton, plan.skeleton_radius), SKELETON_RGB)
        if plan.ghost_skeleton is not None:
            _draw_mesh(root["ghost"], _skeleton_mesh(plan.ghost_skeleton, plan.skeleton_radius),
                       options.ghost_color, options.ghost_opacity)
    if len(plan.points):
        _draw_mesh(root["points"], sphere_mesh(plan.points, plan.point_radius), POINT_RGB)
        _draw_mesh(root["residuals"], tube_mesh(plan.residual_starts, plan.residual_ends, 0.35 * plan.point_radius),
                   RESIDUAL_RGB)
    sentinel = vis[SENTINEL]
    sentinel.set_object(mg.Sphere(1e-6), _material((1.0, 1.0, 1.0)))
    sentinel.set_property("visible", False)
    return plan.info


def build_scene(vis, nominal: KinematicModel, calibrated: KinematicModel | None = None,
                data: MeasurementSet | None = None, options: ViewOptions = ViewOptions()) -> ViewInfo:
    """Draw the view into a ``meshcat.Visualizer`` (replacing anything under /meshcat/modcal)."""
    return prepare_scene(nominal, calibrated, data, options).draw(vis)
