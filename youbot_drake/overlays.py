"""What the robot thinks, drawn in Meshcat beside the world: the autonomy's overlays.

`AutonomyOverlay` is a harness system: it reads the autonomy's exported outputs (`map.grid`,
`estimate.pose`, `estimate.particles`, `planner.status`, `mission.view`), the lidar's
`hokuyo.points` and, for the true pose beside the estimate, `ground_truth.youbot_pose`, and
draws them under `/autonomy/`, one child per layer, so each can be switched off in Meshcat's
control panel:

- `map`: the occupancy grid on the floor (free light blue, occupied dark blue, unknown grey),
  as one textured square;
- `estimate` and `truth`: the estimated pose (orange) and the true one (green), as discs with
  a nose;
- `particles`: the particle filter's cloud (beacon localization only);
- `path` and `goal`: the path the planner follows and where it leads (a frontier or a pose);
- `lidar`: the scan's hit points, placed at the estimated pose (where the robot thinks they are);
- `tables` and `objects`: the tables found, coloured by role (target green, spread orange,
  packed red, unknown grey), and the objects clustered on the source table, as transparent
  boxes and cylinders;
- `phase`: the mission's phase, as a label lying on the floor south of the map (seen from the
  overview camera; a replay has it too), and as the label of a button in the control panel
  ("phase: explore").

Everything but `truth` is in the robot's map frame. That is the world's frame, except in SLAM,
where the map frame is the robot's start pose: `map_in_world` (x, y, yaw; the harness knows it,
the robot does not) then places those layers in the world.

It draws from periodic publish events, the map once a second and the rest a few times a
second, so the plant's steps never call into Python. The autonomy itself draws nothing.

In a recorded replay a layer changes by visibility: Meshcat's animation records transforms
and properties, not objects, so each new drawing of a layer is an object of its own
(`/autonomy/map/0042`) that is visible from the frame it was drawn to the frame of the next.
A layer is drawn again only when what it shows changed.
"""

from __future__ import annotations

import dataclasses as dc
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Cylinder, Mesh, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import LeafSystem

from youbot_drake import planar, ticks
from youbot_drake.autonomy.mapping.mapper import sensor_pose
from youbot_drake.autonomy.mission.state_machine import MissionView
from youbot_drake.autonomy.perception.tables import TABLE_HEIGHT_M
from youbot_drake.autonomy.planning.planner import PlannerStatus

ROOT = "/autonomy"
LAYERS = ("map", "estimate", "truth", "particles", "path", "goal", "lidar", "tables", "objects", "phase")
# The layers drawn in the world's frame; the others are in the robot's map frame.
WORLD_FRAME_LAYERS = ("truth",)
# The map's colours (RGB): free, occupied, unknown.
FREE_RGB = (150, 200, 255)
OCCUPIED_RGB = (20, 40, 120)
UNKNOWN_RGB = (170, 170, 170)
ROLE_RGBA = {"target": Rgba(0.1, 0.8, 0.2, 0.45), "spread": Rgba(1.0, 0.55, 0.0, 0.45),
             "packed": Rgba(0.9, 0.1, 0.1, 0.45)}
UNKNOWN_ROLE_RGBA = Rgba(0.6, 0.6, 0.6, 0.35)


@dc.dataclass(frozen=True)
class OverlaySettings:
    map_period_s: float = 1.0
    period_s: float = 0.5    # particles, path, goal, lidar, tables, objects, phase
    pose_period_s: float = 0.2
    # The cloud and the scan are thinned to this many points.
    max_particles: int = 150
    max_lidar_points: int = 256
    # The map is drawn again when at least this many cells changed.
    min_map_change_cells: int = 1
    map_z_m: float = 0.005   # just above the floor
    lidar_z_m: float = 0.2
    particles_z_m: float = 0.12
    # The phase's label: its width (m) and its gap south of the map (m).
    label_width_m: float = 6.0
    label_gap_m: float = 0.3


# A replay keeps every drawing (about 1.6 kB each besides its points, measured): fewer and
# thinner ones keep a whole mission's replay under 30 MB (README, *Measured*).
REPLAY_SETTINGS = OverlaySettings(period_s=1.0, pose_period_s=0.5, max_particles=80, max_lidar_points=120,
                                  min_map_change_cells=30)


MAP_PALETTE = (UNKNOWN_RGB, FREE_RGB, OCCUPIED_RGB)


def map_image(grid) -> Image.Image:
    """The grid as a paletted image (rows from the top = north): unknown 0, free 1, occupied 2,
    coloured by MAP_PALETTE (a third of the bytes of an RGB PNG)."""
    classes = np.zeros(grid.shape, dtype=np.uint8)
    classes[grid.free()] = 1
    classes[grid.occupied()] = 2
    image = Image.fromarray(classes[::-1], mode="P")  # row 0 of the grid is its south edge
    image.putpalette([c for rgb in MAP_PALETTE for c in rgb])
    return image


def label_image(text: str) -> Image.Image:
    """Dark text on white, an image 8 times as wide as high, for a label on the floor."""
    image = Image.new("RGB", (640, 80), (255, 255, 255))
    ImageDraw.Draw(image).text((12, 10), text, font=ImageFont.load_default(size=48), fill=(20, 20, 20))
    return image


def on_floor(x: float, y: float, yaw: float, z: float = 0.0) -> RigidTransform:
    """A planar pose (m, rad) at height z, as Meshcat's transform."""
    return RigidTransform(RotationMatrix.MakeZRotation(yaw), [x, y, z])


def thin(points: np.ndarray, k: int) -> np.ndarray:
    """At most k of the rows of points, evenly spread."""
    if len(points) <= k:
        return points
    return points[np.linspace(0, len(points) - 1, k).astype(int)]


def hits_in_world(points_S: np.ndarray, pose) -> np.ndarray:
    """The lidar's hit points (3 x N in its frame, NaN = no hit) as (k, 2) world x, y at the
    base pose (x, y, yaw)."""
    xy = points_S.reshape(3, -1)[:2].T
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    return planar.to_world(sensor_pose(pose), xy)


class Layer:
    """One child of /autonomy/: its drawings, live and in a recording (see the module)."""

    def __init__(self, meshcat, name: str, recording: bool):
        self.path = f"{ROOT}/{name}"
        self._meshcat = meshcat
        self._recording = recording
        self._count = 0
        self._shown = None  # the path of the drawing now visible
        self.key = None      # what the shown drawing shows (to draw only on a change)
        meshcat.SetProperty(self.path, "visible", True)

    def draw(self, t: float, key, draw) -> None:
        """Draws `draw(path)` as the layer's new content at time t, unless `key` is unchanged."""
        if self._shown is not None and _same(key, self.key):
            return
        self.key = key
        if not self._recording:
            self._shown = f"{self.path}/now"
            draw(self._shown)
            self._meshcat.SetProperty(self._shown, "visible", True)
            return
        path = f"{self.path}/{self._count:04d}"
        self._count += 1
        draw(path)
        self._meshcat.SetProperty(path, "visible", False, 0.0)
        self._set_visible(path, True, t)
        if self._shown is not None:
            self._set_visible(self._shown, False, t)
        self._shown = path

    def clear(self, t: float) -> None:
        """Nothing to show from t on."""
        if self._shown is None or self.key is None:
            return
        self._set_visible(self._shown, False, t)
        if self._recording:
            self._shown = None
        self.key = None

    def _set_visible(self, path: str, visible: bool, t: float) -> None:
        # Live (the final scene of a replay too), and in the recording at t.
        self._meshcat.SetProperty(path, "visible", visible)
        if self._recording:
            self._meshcat.SetProperty(path, "visible", visible, t)


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b)
    return a == b


class AutonomyOverlay(LeafSystem):
    """Draws the autonomy's outputs in Meshcat (see the module). Inputs, each declared only
    when asked for in `inputs`: `map.grid`, `estimate.pose` [3], `ground_truth.youbot_pose` [3],
    `estimate.particles` ((N, 3)), `planner.status`, `mission.view`, `hokuyo.points` [3 N].
    `recording`: the Meshcat is recording a replay (each drawing kept, shown by visibility)."""

    def __init__(self, meshcat, inputs, recording: bool = False, settings: OverlaySettings = OverlaySettings(),
                 num_rays: int = 512, map_in_world=None):
        super().__init__()
        self._meshcat = meshcat
        self._settings = settings
        self._recording = recording
        self._ports = {}
        kinds = {"map.grid": object(), "estimate.particles": np.zeros((0, 3)),
                 "planner.status": PlannerStatus(0, "idle"), "mission.view": MissionView("")}
        sizes = {"estimate.pose": 3, "ground_truth.youbot_pose": 3, "hokuyo.points": 3 * num_rays}
        for name in inputs:
            if name in kinds:
                self._ports[name] = self.DeclareAbstractInputPort(name, AbstractValue.Make(kinds[name]))
            else:
                self._ports[name] = self.DeclareVectorInputPort(name, sizes[name])
        self._layers = {name: Layer(meshcat, name, recording) for name in LAYERS}
        if map_in_world is not None:
            x, y, yaw = map_in_world
            X_WM = on_floor(x, y, yaw)
            for name in LAYERS:
                if name not in WORLD_FRAME_LAYERS:
                    meshcat.SetTransform(self._layers[name].path, X_WM)
                    if recording:
                        meshcat.SetTransform(self._layers[name].path, X_WM, 0.0)
        self._phase_button = None
        self._scratch = tempfile.TemporaryDirectory(prefix="youbot-overlay-")
        self._images = 0
        self._map_corner_xy = None  # the map's south-west corner and size (m), once drawn
        self._markers_drawn = False
        # After the stages of a control period have ticked (ticks.py), so each view is fresh.
        offset = ticks.ACTION_S + 0.0005
        self.DeclarePeriodicPublishEvent(settings.map_period_s, offset, self._draw_map)
        self.DeclarePeriodicPublishEvent(settings.period_s, offset, self._draw_rest)
        self.DeclarePeriodicPublishEvent(settings.pose_period_s, offset, self._draw_poses)

    def _has(self, name: str) -> bool:
        return name in self._ports

    def _eval(self, name: str, context):
        return self._ports[name].Eval(context)

    # -- the map --------------------------------------------------------------------------

    def _draw_map(self, context):
        if not self._has("map.grid"):
            return
        grid = self._eval("map.grid", context)
        image = map_image(grid)
        classes = np.asarray(image)
        layer = self._layers["map"]
        if layer.key is not None and layer.key.shape == classes.shape:
            if np.count_nonzero(layer.key != classes) < self._settings.min_map_change_cells:
                return
        layer.draw(context.get_time(), classes, lambda path: self._set_image(path, grid, image))

    def _set_image(self, path: str, grid, image: Image.Image) -> None:
        """A square on the floor where the grid lies, textured with its image."""
        (x0, y0), size = grid.lower_left_xy, grid.settings.size_m
        self._map_corner_xy = (x0, y0, size)
        self._textured_quad(path, image, (x0, y0), (x0 + size, y0 + size), self._settings.map_z_m, 0.85)

    def _textured_quad(self, path: str, image: Image.Image, low_xy, high_xy, z: float, opacity: float) -> None:
        """A rectangle on the floor from low_xy to high_xy at height z, textured with image (top
        edge north): an OBJ with its material and PNG, which Meshcat sends to the browser and
        keeps in a replay."""
        stem = Path(self._scratch.name) / f"image{self._images}"
        self._images += 1
        image.save(stem.with_suffix(".png"), optimize=True)
        stem.with_suffix(".mtl").write_text(f"newmtl image\nKa 1 1 1\nKd 1 1 1\nd {opacity}\n"
                                            f"map_Kd {stem.name}.png\n")
        (x0, y0), (x1, y1) = low_xy, high_xy
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        stem.with_suffix(".obj").write_text(
            f"mtllib {stem.name}.mtl\n" + "".join(f"v {x} {y} {z}\n" for x, y in corners)
            + "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nusemtl image\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
        self._meshcat.SetObject(path, Mesh(str(stem.with_suffix(".obj"))))
        for suffix in (".obj", ".mtl", ".png"):
            stem.with_suffix(suffix).unlink()

    # -- the poses ------------------------------------------------------------------------

    def _draw_poses(self, context):
        t = context.get_time()
        if not self._markers_drawn:
            self._markers_drawn = True
            for name, rgba in (("estimate", Rgba(1.0, 0.5, 0.0, 0.8)), ("truth", Rgba(0.1, 0.8, 0.2, 0.8))):
                if self._has("estimate.pose" if name == "estimate" else "ground_truth.youbot_pose"):
                    self._pose_marker(f"{ROOT}/{name}/marker", rgba)
        for name, port in (("estimate", "estimate.pose"), ("truth", "ground_truth.youbot_pose")):
            if not self._has(port):
                continue
            x, y, yaw = self._eval(port, context)
            if np.all(np.isfinite([x, y, yaw])):
                X = on_floor(x, y, yaw)
                # Live too while recording (a replay's recording leaves the live view alone).
                self._meshcat.SetTransform(f"{ROOT}/{name}/marker", X)
                if self._recording:
                    self._meshcat.SetTransform(f"{ROOT}/{name}/marker", X, t)

    def _pose_marker(self, path: str, rgba: Rgba) -> None:
        self._meshcat.SetObject(f"{path}/disc", Cylinder(0.12, 0.02), rgba)
        self._meshcat.SetTransform(f"{path}/disc", RigidTransform([0.0, 0.0, 0.45]))
        self._meshcat.SetObject(f"{path}/nose", Box(0.3, 0.04, 0.02), rgba)
        self._meshcat.SetTransform(f"{path}/nose", RigidTransform([0.15, 0.0, 0.45]))

    # -- the rest -------------------------------------------------------------------------

    def _draw_rest(self, context):
        t = context.get_time()
        s = self._settings
        if self._has("estimate.particles"):
            cloud = thin(self._eval("estimate.particles", context), s.max_particles)
            layer = self._layers["particles"]
            if len(cloud):
                xyz = np.column_stack([cloud[:, :2], np.full(len(cloud), s.particles_z_m)])
                layer.draw(t, np.round(xyz, 3), lambda path: self._cloud(path, xyz, 0.06, Rgba(0.9, 0.1, 0.6, 1)))
        if self._has("planner.status"):
            self._draw_path(t, self._eval("planner.status", context))
        if self._has("hokuyo.points") and self._has("estimate.pose"):
            pose = self._eval("estimate.pose", context)
            if np.all(np.isfinite(pose)):
                xy = thin(hits_in_world(self._eval("hokuyo.points", context), pose), s.max_lidar_points)
                xyz = np.column_stack([xy, np.full(len(xy), s.lidar_z_m)])
                self._layers["lidar"].draw(t, np.round(xyz, 3), lambda path: self._cloud(path, xyz, 0.08,
                                                                                          Rgba(1.0, 0.1, 0.1, 1)))
        if self._has("mission.view"):
            self._draw_mission(t, self._eval("mission.view", context))

    def _cloud(self, path: str, xyz: np.ndarray, size_m: float, rgba: Rgba) -> None:
        cloud = PointCloud(len(xyz), Fields(BaseField.kXYZs))
        cloud.mutable_xyzs()[:] = xyz.T
        self._meshcat.SetObject(path, cloud, size_m, rgba)

    def _draw_path(self, t: float, status: PlannerStatus) -> None:
        path_layer, goal_layer = self._layers["path"], self._layers["goal"]
        if status.path_xy is not None and len(status.path_xy) >= 2:
            xyz = np.column_stack([status.path_xy, np.full(len(status.path_xy), 0.03)])
            path_layer.draw(t, np.round(xyz, 3),
                            lambda path: self._meshcat.SetLine(path, xyz.T, 3.0, Rgba(0.1, 0.3, 1.0, 1)))
        else:
            path_layer.clear(t)
        if status.target_xy is not None:
            x, y = status.target_xy[:2]
            goal_layer.draw(t, (round(float(x), 3), round(float(y), 3)), lambda path: self._goal(path, x, y))
        else:
            goal_layer.clear(t)

    def _goal(self, path: str, x: float, y: float) -> None:
        self._meshcat.SetObject(f"{path}/ball", Sphere(0.12), Rgba(0.1, 0.3, 1.0, 0.9))
        self._meshcat.SetTransform(f"{path}/ball", RigidTransform([x, y, 0.3]))

    def _draw_mission(self, t: float, view: MissionView) -> None:
        roles = dict(view.roles)
        tables = tuple((round(float(tb.center_xy[0]), 3), round(float(tb.center_xy[1]), 3),
                        round(float(tb.radius_m), 3), roles.get(i)) for i, tb in enumerate(view.tables))
        if tables:
            self._layers["tables"].draw(t, tables, lambda path: self._tables(path, tables))
        objects = tuple((o.shape, *np.round(o.center_xyz, 3), round(float(o.height_m), 3),
                         *np.round(o.footprint_m, 3), round(float(o.yaw_rad), 3)) for o in view.objects)
        if objects:
            self._layers["objects"].draw(t, objects, lambda path: self._objects(path, objects))
        else:
            self._layers["objects"].clear(t)
        self._show_phase(t, view.phase)

    def _tables(self, path: str, tables) -> None:
        for i, (x, y, radius, role) in enumerate(tables):
            self._meshcat.SetObject(f"{path}/table{i}", Cylinder(radius, 0.04), ROLE_RGBA.get(role, UNKNOWN_ROLE_RGBA))
            self._meshcat.SetTransform(f"{path}/table{i}", RigidTransform([x, y, TABLE_HEIGHT_M + 0.03]))

    def _objects(self, path: str, objects) -> None:
        rgba = Rgba(1.0, 0.9, 0.1, 0.5)
        for i, (shape, x, y, z, height, along, across, yaw) in enumerate(objects):
            shape = Cylinder(along / 2, height) if shape == "cylinder" else Box(along, across, height)
            self._meshcat.SetObject(f"{path}/object{i}", shape, rgba)
            self._meshcat.SetTransform(f"{path}/object{i}", on_floor(x, y, yaw, z))

    def _show_phase(self, t: float, phase: str) -> None:
        """The phase as a label on the floor south of the map, and as a button's label (a
        button is what Meshcat's panel shows as text)."""
        label = f"phase: {phase}"
        if self._map_corner_xy is not None:
            x0, y0, size = self._map_corner_xy
            s = self._settings
            low = (x0 + size / 2 - s.label_width_m / 2, y0 - s.label_gap_m - s.label_width_m / 8)
            high = (x0 + size / 2 + s.label_width_m / 2, y0 - s.label_gap_m)
            self._layers["phase"].draw(t, label, lambda path: self._textured_quad(path, label_image(label), low, high,
                                                                                  s.map_z_m, 1.0))
        if label == self._phase_button:
            return
        if self._phase_button is not None:
            self._meshcat.DeleteButton(self._phase_button, strict=False)
        self._meshcat.AddButton(label)
        self._phase_button = label


OVERLAY_INPUTS = ("map.grid", "estimate.pose", "estimate.particles", "planner.status", "mission.view")


def add_overlays(builder, meshcat, station, autonomy, recording: bool = False,
                 settings: OverlaySettings | None = None, map_in_world=None) -> AutonomyOverlay:
    """Adds an AutonomyOverlay beside `autonomy` (a diagram exporting some of OVERLAY_INPUTS;
    a teleop's estimator and mapper do too) and wires it: those outputs, the station's
    `hokuyo.points` and `ground_truth.youbot_pose`. `settings` default: REPLAY_SETTINGS when
    recording, else OverlaySettings(). `map_in_world`: the robot's map frame in the world (x, y,
    yaw), when it is not the world's own (SLAM: the start pose)."""
    if settings is None:
        settings = REPLAY_SETTINGS if recording else OverlaySettings()
    inputs = [n for n in OVERLAY_INPUTS if autonomy.HasOutputPort(n)] + ["hokuyo.points", "ground_truth.youbot_pose"]
    num_rays = station.GetOutputPort("hokuyo.points").size() // 3
    overlay = builder.AddNamedSystem("overlays", AutonomyOverlay(meshcat, inputs, recording, settings, num_rays,
                                                                  map_in_world))
    for name in inputs:
        source = autonomy if autonomy.HasOutputPort(name) else station
        builder.Connect(source.GetOutputPort(name), overlay.GetInputPort(name))
    return overlay
