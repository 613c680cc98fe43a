"""Random rooms: pure sampling of scene parameters, MjSpec construction, scene.json round trip.

A scene is a 3.3 x 3.3 x 2.5 m room (floor, four walls, ceiling), a 0.6 m landing platform, 0-10
grey cuboid obstacles resting on the floor, and the drone landed at its start pose.
"""

import dataclasses
import importlib.resources
import json
import pathlib

import mujoco
import numpy as np

from tello_mj.sim import appearance as looks
from tello_mj.sim import geometry
from tello_mj.sim.config import RoomConfig

SCENE_VERSION = 2  # 2: the room's appearance; version 1 files load with the default one


def _mjcf_dir() -> pathlib.Path:
  """The MJCF assets: tello_mj/mjcf inside an installed wheel, the top-level mjcf/ of a checkout."""
  installed = pathlib.Path(str(importlib.resources.files("tello_mj") / "mjcf"))
  return installed if installed.is_dir() else pathlib.Path(__file__).resolve().parents[2] / "mjcf"


MJCF_DIR = _mjcf_dir()
TELLO_XML = MJCF_DIR / "tello" / "tello.xml"
MARKER_PNG = MJCF_DIR / "platform" / "assets" / "marker.png"

TELLO_HALF = (0.049, 0.04625, 0.0205)  # collision box half-extents of mjcf/tello (m)
WALL_THICKNESS = 0.05  # (m)
CLEARANCE_GROUP = 5  # geom group of the grown room that path checks cast rays against
CLEARANCE_TOL = 1e-4  # the grown room stops this short of the drone resting on a surface (m)
DRONE_RADIUS = float(np.hypot(*TELLO_HALF[:2]))  # vertical cylinder holding the box at any yaw (m)
DRONE_HALF_HEIGHT = TELLO_HALF[2]  # (m)


def landing_drop(ray_distance):
  """How far the drone descends to rest on the surface a downward ray (m) hit.

  The grown room stops CLEARANCE_TOL short of the real surface; numpy arrays work as well.
  """
  return np.maximum(0.0, ray_distance - CLEARANCE_TOL)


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
  appearance: looks.Appearance = looks.Appearance()  # how it looks (default: the grey room)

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


def sample_scene(room: RoomConfig, rng: np.random.Generator, n_obstacles: int | None = None,
                 appearance: str = "default", without: tuple = ()) -> SceneParams:
  """Draws a random scene.

  Args:
    room: room, platform and obstacle constants.
    rng: the only source of randomness.
    n_obstacles: fixed obstacle count; None draws it from U{0..room.max_obstacles}.
    appearance: the look's mode (tello_mj.sim.appearance.MODES), drawn after the geometry, so the
      geometry of a seed is the same in every one; "default" draws nothing.
    without: parts taken from the drawn look (tello_mj.sim.appearance.without); the draws stay the same.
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
  return SceneParams(room=room, platform=platform, start=start, obstacles=tuple(obstacles),
                     appearance=looks.without(looks.draw(appearance, rng, room.size), without))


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


@dataclasses.dataclass(frozen=True)
class Geom:
  """One world geom: name, MuJoCo type, centre (m), quaternion, size (m), look (material or rgba)."""

  name: str
  type: int
  pos: tuple
  quat: tuple
  size: tuple
  material: str = ""
  rgba: tuple = (0.5, 0.5, 0.5, 1.0)
  group: int = 0


def _room_boxes(room: RoomConfig) -> list[tuple]:
  """Floor, ceiling and walls: (name, centre, yaw, half-extents, material), all in metres."""
  sx, sy, sz = room.size
  t = WALL_THICKNESS
  return [
      ("floor", (sx / 2, sy / 2, -t / 2), 0.0, (sx / 2 + t, sy / 2 + t, t / 2), "floor"),
      ("ceiling", (sx / 2, sy / 2, sz + t / 2), 0.0, (sx / 2 + t, sy / 2 + t, t / 2), "ceiling"),
      ("wall_n", (sx / 2, sy + t / 2, sz / 2), 0.0, (sx / 2 + t, t / 2, sz / 2), "wall"),
      ("wall_s", (sx / 2, -t / 2, sz / 2), 0.0, (sx / 2 + t, t / 2, sz / 2), "wall"),
      ("wall_e", (sx + t / 2, sy / 2, sz / 2), 0.0, (t / 2, sy / 2, sz / 2), "wall"),
      ("wall_w", (-t / 2, sy / 2, sz / 2), 0.0, (t / 2, sy / 2, sz / 2), "wall"),
  ]


def _grown(name: str, pos, yaw: float, half, radius: float, height: float,
           alpha: float = 0.2) -> list[Geom]:
  """A box grown by a vertical cylinder (radius, half-height): two boxes and four posts.

  A ray from the drone's centre hits this shape exactly when the cylinder around the drone's
  collision box, swept along the ray, would touch the original box (a Minkowski sum).
  """
  hx, hy, hz = half
  top = hz + height - CLEARANCE_TOL
  quat = tuple(geometry.yaw_quat(yaw))
  rot = geometry.yaw_matrix(yaw)
  box, cyl = int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_CYLINDER)
  look = dict(rgba=(1.0, 0.0, 0.0, alpha), group=CLEARANCE_GROUP)
  geoms = [Geom(f"{name}_grow_x", box, tuple(pos), quat, (hx + radius, hy, top), **look),
           Geom(f"{name}_grow_y", box, tuple(pos), quat, (hx, hy + radius, top), **look)]
  for k, (sx, sy) in enumerate([(1, 1), (-1, 1), (-1, -1), (1, -1)]):
    corner = np.asarray(pos) + rot @ np.array([sx * hx, sy * hy, 0.0])
    geoms.append(Geom(f"{name}_grow_c{k}", cyl, tuple(corner), (1.0, 0.0, 0.0, 0.0),
                      (radius, top, 0.0), **look))
  return geoms


PARKED = Obstacle(x=1.0, y=1.0, yaw=0.0, size=(0.01, 0.01, 0.01), grey=0.0)  # an unused slot
PARK_DEPTH = -1.0  # parked obstacles sit this far below the floor, out of every ray and view (m)


def scene_geoms(params: SceneParams, slots: int | None = None) -> list[Geom]:
  """Every world geom of the scene, with each box's grown twin (group CLEARANCE_GROUP) after it.

  With `slots`, obstacles 0..slots-1 all exist and the unused ones are parked below the floor, so
  that one compiled model can serve every scene (see `Stage`).
  """
  room = params.room
  radius, height = DRONE_RADIUS, DRONE_HALF_HEIGHT
  box = int(mujoco.mjtGeom.mjGEOM_BOX)
  half = room.platform_size / 2
  p = params.platform
  boxes = [*_room_boxes(room),
           ("platform", (p.x, p.y, room.platform_thickness / 2), p.yaw,
            (half, half, room.platform_thickness / 2), "marker")]
  slots = len(params.obstacles) if slots is None else slots
  if slots < len(params.obstacles):
    raise ValueError(f"{len(params.obstacles)} obstacles do not fit {slots} slots")
  geoms = []
  for name, pos, yaw, size, material in boxes:
    geoms.append(Geom(name, box, pos, tuple(geometry.yaw_quat(yaw)), size, material=material))
    if name == "platform":
      geoms += _grown(name, pos, yaw, size, radius, height)
    else:  # floor, walls, ceiling: seen only from inside, where a uniformly grown box is exact
      geoms.append(Geom(f"{name}_grow", box, pos, (1.0, 0.0, 0.0, 0.0),
                        (size[0] + radius, size[1] + radius, size[2] + height - CLEARANCE_TOL),
                        rgba=(1.0, 0.0, 0.0, 0.2), group=CLEARANCE_GROUP))
  for k in range(slots):
    used = k < len(params.obstacles)
    o = params.obstacles[k] if used else PARKED
    z = o.size[2] / 2 if used else PARK_DEPTH
    size = tuple(s / 2 for s in o.size)
    # Parked slots are also fully transparent: ray casts and rendering skip such geoms early.
    geoms.append(Geom(f"obstacle_{k}", box, (o.x, o.y, z), tuple(geometry.yaw_quat(o.yaw)), size,
                      rgba=(o.grey, o.grey, o.grey, 1.0 if used else 0.0)))
    geoms += _grown(f"obstacle_{k}", (o.x, o.y, z), o.yaw, size, radius, height, 0.2 if used else 0.0)
  return geoms


def is_free(params: SceneParams, position) -> bool:
  """True when the drone's bounding cylinder at `position` (m) touches no wall and no obstacle."""
  x, y, z = position
  radius, height = DRONE_RADIUS, DRONE_HALF_HEIGHT
  sx, sy, sz = params.room.size
  if not (radius < x < sx - radius and radius < y < sy - radius and height < z < sz - height):
    return False
  if z - height < params.room.platform_thickness:
    return False
  for o in params.obstacles:
    if z - height < o.size[2] and geometry.point_rect_distance(
        (x, y), (o.x, o.y), (o.size[0] / 2, o.size[1] / 2), o.yaw) < radius:
      return False
  return True


def start_position(params: SceneParams) -> np.ndarray:
  """(3,) collision-box centre of the drone landed at its start (m)."""
  return np.array([params.start.x, params.start.y, TELLO_HALF[2]])


def build_spec(params: SceneParams, slots: int | None = None) -> mujoco.MjSpec:
  """Builds the MuJoCo scene (room, platform, obstacles, the Tello at its start pose) in the
  default look.

  Every box of the room also gets a grown twin in geom group CLEARANCE_GROUP (invisible, no
  contacts) for the drone's ray-cast path checks; see `_grown`. `slots`: see `scene_geoms`.
  (A Stage adds the appearances' bank to it: tello_mj.sim.stage.add_looks_bank.)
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
  for g in scene_geoms(params, slots):
    look = dict(material=g.material) if g.material else dict(rgba=list(g.rgba))
    extra = dict(group=g.group, contype=0, conaffinity=0) if g.group == CLEARANCE_GROUP else {}
    spec.worldbody.add_geom(name=g.name, type=mujoco.mjtGeom(g.type), pos=list(g.pos),
                            quat=list(g.quat), size=list(g.size), **look, **extra)
  spec.worldbody.add_light(name="top", pos=[room.size[0] / 2, room.size[1] / 2, room.size[2] - 0.05],
                           dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                           castshadow=False, diffuse=[0.5, 0.5, 0.5])
  body = spec.body("tello")
  body.pos = list(start_position(params))
  body.quat = geometry.yaw_quat(params.start.yaw)
  return spec



# ----------------------------------------------------------------------------------------------
# scene.json: every parameter, versioned.


def scene_to_dict(params: SceneParams) -> dict:
  return {"version": SCENE_VERSION, **dataclasses.asdict(params), "appearance": looks.to_dict(params.appearance)}


def scene_from_dict(raw: dict) -> SceneParams:
  """Inverse of `scene_to_dict` (version 1 files: the default appearance); raises SceneFileError
  with what to do when it cannot."""
  version = raw.get("version") if isinstance(raw, dict) else None
  if version not in (1, SCENE_VERSION):
    raise SceneFileError(f"scene version {version!r} is not supported (this tello-mj reads "
                         f"versions 1 and {SCENE_VERSION}); regenerate it with 'tello-mj gen-scene'")
  try:
    room = raw["room"]
    return SceneParams(
        room=RoomConfig(**{**room, "size": tuple(room["size"])}),
        platform=Pose2D(**raw["platform"]),
        start=Pose2D(**raw["start"]),
        obstacles=tuple(Obstacle(**{**o, "size": tuple(o["size"])}) for o in raw["obstacles"]),
        appearance=looks.from_dict(raw["appearance"]) if version >= 2 else looks.Appearance(),
    )
  except (KeyError, TypeError, ValueError) as e:
    raise SceneFileError(f"scene file is malformed ({type(e).__name__}: {e}); regenerate it") from e


def save_scene(params: SceneParams, path: pathlib.Path) -> None:
  pathlib.Path(path).write_text(json.dumps(scene_to_dict(params), indent=2) + "\n")


def load_scene(path: pathlib.Path, without: tuple = ()) -> SceneParams:
  """The scene of a scene.json; `without`: parts taken from its look (tello_mj.sim.appearance.without)."""
  try:
    raw = json.loads(pathlib.Path(path).read_text())
  except json.JSONDecodeError as e:
    raise SceneFileError(f"{path} is not valid JSON ({e}); regenerate it") from e
  params = scene_from_dict(raw)
  return dataclasses.replace(params, appearance=looks.without(params.appearance, without)) if without else params


def write_mjcf(spec: mujoco.MjSpec, out_dir: pathlib.Path) -> pathlib.Path:
  """Writes scene.xml and the marker texture it references into `out_dir`; returns the xml path."""
  out_dir = pathlib.Path(out_dir)
  (out_dir / MARKER_PNG.name).write_bytes(MARKER_PNG.read_bytes())
  path = out_dir / "scene.xml"
  path.write_text(spec.to_xml())
  return path
