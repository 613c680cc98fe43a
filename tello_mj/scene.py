"""Random rooms: pure sampling of scene parameters, MjSpec construction, scene.json round trip.

A scene is a 3.3 x 3.3 x 2.5 m room (floor, four walls, ceiling), a 0.6 m landing platform, 0-10
grey cuboid obstacles resting on the floor, and the drone landed at its start pose.
"""

import dataclasses
import json
import pathlib

import mujoco
import numpy as np

from tello_mj import geometry
from tello_mj.config import RoomConfig

SCENE_VERSION = 1
MJCF_DIR = pathlib.Path(__file__).resolve().parent.parent / "mjcf"
TELLO_XML = MJCF_DIR / "tello" / "tello.xml"
MARKER_PNG = MJCF_DIR / "platform" / "assets" / "marker.png"

TELLO_HALF = (0.049, 0.04625, 0.0205)  # collision box half-extents of mjcf/tello (m)
WALL_THICKNESS = 0.05  # (m)
CLEARANCE_GROUP = 5  # geom group of the grown room that path checks cast rays against
CLEARANCE_TOL = 1e-4  # the grown room stops this short of the drone resting on a surface (m)


class SceneFileError(ValueError):
  """A scene.json that cannot be read: wrong version, missing or malformed fields."""


@dataclasses.dataclass(frozen=True)
class Obstacle:
  """A cuboid resting on the floor: centre (x, y) (m), yaw (rad), full edges (m), grey in [0, 1]."""

  x: float
  y: float
  yaw: float
  size: tuple[float, float, float]
  grey: float

  @property
  def volume(self) -> float:
    return float(np.prod(self.size))


@dataclasses.dataclass(frozen=True)
class Pose2D:
  """A position on the floor (m) and a heading (rad)."""

  x: float
  y: float
  yaw: float


@dataclasses.dataclass(frozen=True)
class SceneParams:
  """Everything that defines one scene; `build_spec` turns it into MuJoCo."""

  room: RoomConfig
  platform: Pose2D
  start: Pose2D
  obstacles: tuple[Obstacle, ...]

  @property
  def total_obstacle_volume(self) -> float:
    return sum(o.volume for o in self.obstacles)


# ----------------------------------------------------------------------------------------------
# Sampling (pure: the same config and rng state give the same scene).


def _platform_footprint(room: RoomConfig, pose: Pose2D) -> np.ndarray:
  half = room.platform_size / 2
  return geometry.footprint((pose.x, pose.y), (half, half), pose.yaw)


def _start_footprint(room: RoomConfig, pose: Pose2D) -> np.ndarray:
  m = room.start_margin
  return geometry.footprint((pose.x, pose.y), (TELLO_HALF[0] + m, TELLO_HALF[1] + m), pose.yaw)


def _obstacle_footprint(o: Obstacle) -> np.ndarray:
  return geometry.footprint((o.x, o.y), (o.size[0] / 2, o.size[1] / 2), o.yaw)


def _sample_inside(rng: np.random.Generator, room: RoomConfig, half: tuple[float, float]) -> Pose2D:
  """A pose whose rotated rectangle of half-extents `half` lies fully inside the room."""
  yaw = float(rng.uniform(0, 2 * np.pi))
  ex, ey = geometry.half_extent_xy(half, yaw)
  x = float(rng.uniform(ex, room.size[0] - ex))
  y = float(rng.uniform(ey, room.size[1] - ey))
  return Pose2D(x, y, yaw)


def sample_scene(room: RoomConfig, rng: np.random.Generator, n_obstacles: int | None = None) -> SceneParams:
  """Draws a random scene.

  Args:
    room: room, platform and obstacle constants.
    rng: the only source of randomness.
    n_obstacles: fixed obstacle count; None draws it from U{0..room.max_obstacles}.
  Returns:
    SceneParams with obstacles that overlap neither the platform nor the drone start footprint.
  """
  if n_obstacles is None:
    n_obstacles = int(rng.integers(0, room.max_obstacles + 1))
  if not 0 <= n_obstacles <= room.max_obstacles:
    raise ValueError(f"n_obstacles must be in 0..{room.max_obstacles}, got {n_obstacles}")
  half_platform = room.platform_size / 2
  platform = _sample_inside(rng, room, (half_platform, half_platform))
  platform_fp = _platform_footprint(room, platform)
  drone_half = (TELLO_HALF[0] + room.wall_margin, TELLO_HALF[1] + room.wall_margin)
  for _ in range(room.max_tries):
    start = _sample_inside(rng, room, drone_half)
    if not geometry.polygons_overlap(_start_footprint(room, start), platform_fp):
      break
  else:
    raise RuntimeError("could not place the drone start off the platform; enlarge the room")
  start_fp = _start_footprint(room, start)
  # Distinct grey levels, shuffled, so neighbouring obstacles stay apart in the image.
  greys = rng.permutation(np.linspace(0.15, 0.65, n_obstacles)) if n_obstacles else []
  obstacles = []
  for grey in greys:
    for _ in range(room.max_tries):
      size = rng.uniform(0.0, room.max_edge, 3).clip(room.min_edge)
      obstacle = Obstacle(
          x=float(rng.uniform(0, room.size[0])),
          y=float(rng.uniform(0, room.size[1])),
          yaw=float(rng.uniform(0, 2 * np.pi)),
          size=tuple(float(s) for s in size),
          grey=float(grey),
      )
      footprint = _obstacle_footprint(obstacle)
      if not (geometry.polygons_overlap(footprint, platform_fp)
              or geometry.polygons_overlap(footprint, start_fp)):
        obstacles.append(obstacle)
        break
    else:
      raise RuntimeError("could not place an obstacle clear of the platform and the start")
  return SceneParams(room=room, platform=platform, start=start, obstacles=tuple(obstacles))


# ----------------------------------------------------------------------------------------------
# MuJoCo construction.


def _add_textures(spec: mujoco.MjSpec) -> None:
  """Light grey room surfaces with enough texture that motion shows in the image."""
  tex = mujoco.mjtTexture.mjTEXTURE_2D
  spec.add_texture(name="floor", type=tex, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                   rgb1=[0.78, 0.78, 0.78], rgb2=[0.66, 0.66, 0.66], width=64, height=64)
  spec.add_texture(name="wall", type=tex, builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT,
                   rgb1=[0.86, 0.86, 0.86], mark=mujoco.mjtMark.mjMARK_RANDOM,
                   markrgb=[0.6, 0.6, 0.6], random=0.04, width=128, height=128)
  spec.add_texture(name="marker", type=tex, file=MARKER_PNG.name)
  spec.add_material(name="floor", textures=["", "floor"], texrepeat=[6, 6], texuniform=True)
  spec.add_material(name="wall", textures=["", "wall"], texrepeat=[2, 2], texuniform=True)
  spec.add_material(name="ceiling", rgba=[0.92, 0.92, 0.92, 1])
  spec.add_material(name="marker", textures=["", "marker"])
  spec.assets = {MARKER_PNG.name: MARKER_PNG.read_bytes()}


def _room_boxes(room: RoomConfig) -> dict:
  """Floor, ceiling and walls: name -> (centre, quat, half-extents, look), all in metres."""
  sx, sy, sz = room.size
  t = WALL_THICKNESS
  flat = [1.0, 0.0, 0.0, 0.0]
  return {
      "floor": ([sx / 2, sy / 2, -t / 2], flat, [sx / 2 + t, sy / 2 + t, t / 2], dict(material="floor")),
      "ceiling": ([sx / 2, sy / 2, sz + t / 2], flat, [sx / 2 + t, sy / 2 + t, t / 2],
                  dict(material="ceiling")),
      "wall_n": ([sx / 2, sy + t / 2, sz / 2], flat, [sx / 2 + t, t / 2, sz / 2], dict(material="wall")),
      "wall_s": ([sx / 2, -t / 2, sz / 2], flat, [sx / 2 + t, t / 2, sz / 2], dict(material="wall")),
      "wall_e": ([sx + t / 2, sy / 2, sz / 2], flat, [t / 2, sy / 2, sz / 2], dict(material="wall")),
      "wall_w": ([-t / 2, sy / 2, sz / 2], flat, [t / 2, sy / 2, sz / 2], dict(material="wall")),
  }


def _add_clearance(spec: mujoco.MjSpec, name: str, pos, quat, half, radius: float,
                   height: float) -> None:
  """Adds a box grown by a vertical cylinder (radius, half-height): two boxes and four posts.

  A ray from the drone's centre hits this shape exactly when the cylinder around the drone's
  collision box, swept along the ray, would touch the original box (a Minkowski sum).
  """
  hx, hy, hz = half
  top = hz + height - CLEARANCE_TOL
  common = dict(group=CLEARANCE_GROUP, contype=0, conaffinity=0, rgba=[1, 0, 0, 0.2])
  rot = geometry.yaw_matrix(geometry.quat_yaw(quat))
  box, cyl = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER
  spec.worldbody.add_geom(name=f"{name}_grow_x", type=box, pos=pos, quat=quat,
                          size=[hx + radius, hy, top], **common)
  spec.worldbody.add_geom(name=f"{name}_grow_y", type=box, pos=pos, quat=quat,
                          size=[hx, hy + radius, top], **common)
  for k, (sx, sy) in enumerate([(1, 1), (-1, 1), (-1, -1), (1, -1)]):
    corner = np.asarray(pos) + rot @ np.array([sx * hx, sy * hy, 0.0])
    spec.worldbody.add_geom(name=f"{name}_grow_c{k}", type=cyl, pos=corner, size=[radius, top, 0],
                            **common)


def build_spec(params: SceneParams) -> mujoco.MjSpec:
  """Builds the MuJoCo scene (room, platform, obstacles, the Tello at its start pose).

  Every box of the room also gets a grown twin in geom group CLEARANCE_GROUP (invisible, no
  contacts) for the drone's ray-cast path checks; see `_add_clearance`.
  """
  room = params.room
  # The scene grows around the drone model, so its classes and materials come along unprefixed.
  spec = mujoco.MjSpec.from_file(str(TELLO_XML))
  spec.modelname = "tello_scene"
  spec.visual.global_.offwidth = 640
  spec.visual.global_.offheight = 480
  spec.visual.quality.offsamples = 0  # no multisampling: 3x faster on llvmpipe
  spec.visual.headlight.ambient = [0.5, 0.5, 0.5]
  spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
  _add_textures(spec)
  boxes = _room_boxes(room)
  p = params.platform
  half = room.platform_size / 2
  boxes["platform"] = ([p.x, p.y, room.platform_thickness / 2], geometry.yaw_quat(p.yaw),
                       [half, half, room.platform_thickness / 2], dict(material="marker"))
  for k, o in enumerate(params.obstacles):
    boxes[f"obstacle_{k}"] = ([o.x, o.y, o.size[2] / 2], geometry.yaw_quat(o.yaw),
                              [s / 2 for s in o.size], dict(rgba=[o.grey, o.grey, o.grey, 1]))
  tello_half = spec.geom("tello_box").size
  radius, height = float(np.hypot(tello_half[0], tello_half[1])), float(tello_half[2])
  for name, (pos, quat, size, look) in boxes.items():
    spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, quat=quat,
                            size=size, **look)
    _add_clearance(spec, name, pos, quat, size, radius, height)
  spec.worldbody.add_light(name="top", pos=[room.size[0] / 2, room.size[1] / 2, room.size[2] - 0.05],
                           dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                           castshadow=False, diffuse=[0.5, 0.5, 0.5])
  body = spec.body("tello")
  body.pos = [params.start.x, params.start.y, tello_half[2]]
  body.quat = geometry.yaw_quat(params.start.yaw)
  return spec


# ----------------------------------------------------------------------------------------------
# scene.json: every parameter, versioned.


def scene_to_dict(params: SceneParams) -> dict:
  return {"version": SCENE_VERSION, **dataclasses.asdict(params)}


def scene_from_dict(raw: dict) -> SceneParams:
  """Inverse of `scene_to_dict`; raises SceneFileError with what to do when it cannot."""
  version = raw.get("version") if isinstance(raw, dict) else None
  if version != SCENE_VERSION:
    raise SceneFileError(f"scene version {version!r} is not supported (this tello-mj reads "
                         f"version {SCENE_VERSION}); regenerate it with 'tello-mj gen-scene'")
  try:
    room = raw["room"]
    return SceneParams(
        room=RoomConfig(**{**room, "size": tuple(room["size"])}),
        platform=Pose2D(**raw["platform"]),
        start=Pose2D(**raw["start"]),
        obstacles=tuple(Obstacle(**{**o, "size": tuple(o["size"])}) for o in raw["obstacles"]),
    )
  except (KeyError, TypeError) as e:
    raise SceneFileError(f"scene file is malformed ({type(e).__name__}: {e}); regenerate it") from e


def save_scene(params: SceneParams, path: pathlib.Path) -> None:
  pathlib.Path(path).write_text(json.dumps(scene_to_dict(params), indent=2) + "\n")


def load_scene(path: pathlib.Path) -> SceneParams:
  try:
    raw = json.loads(pathlib.Path(path).read_text())
  except json.JSONDecodeError as e:
    raise SceneFileError(f"{path} is not valid JSON ({e}); regenerate it") from e
  return scene_from_dict(raw)


def write_mjcf(spec: mujoco.MjSpec, out_dir: pathlib.Path) -> pathlib.Path:
  """Writes scene.xml and the marker texture it references into `out_dir`; returns the xml path."""
  out_dir = pathlib.Path(out_dir)
  (out_dir / MARKER_PNG.name).write_bytes(MARKER_PNG.read_bytes())
  path = out_dir / "scene.xml"
  path.write_text(spec.to_xml())
  return path
