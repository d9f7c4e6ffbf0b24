"""The PyBullet world of the twin: the robot with its scanner, the part and the table.

This package is the only place PyBullet is imported. The world is static: joint states are set,
never simulated, and every question (clearances, later the laser's rays) is a geometric query.

Clearance. A pair of bodies (or robot links) closer than `margin` is a collision, found with
`getClosestPoints`, so both real contacts (negative distance) and near misses count. Three things
keep the check fast and exact (see `World.check_collisions`):
- conservative advancement: a pair is asked again only when the joints have moved enough to
  change its distance past the margin, bounded from the robot's link lengths;
- the part is queried through its bounding box, then tiles of its mesh with their own boxes,
  because a concave mesh query tests every triangle near the link (slow on a fine mesh) and
  is not reliable beyond a short search distance;
- PyBullet reports box/cylinder-to-mesh distances short by a collision margin (1 mm); the world
  measures it once and adds it back.
Limit: a link wholly inside the part's solid, further than the margin from every face, is not
seen (the mesh is queried as triangles); any link entering the part crosses a face first.

Allowed pairs (never reported):
- robot links joined by a joint, where links rigidly fixed together (link_6, flange, tool0,
  laser: the scanner) count as one link;
- robot link pairs that already lie within the margin at the zero configuration: their
  collision envelopes overlap by construction (as MoveIt's setup assistant marks "default"
  collisions); they are listed in `World.allowed_pairs`;
- the part and the table, which it rests on, and the robot's base and the table, which the
  robot may stand against (neither pair moves: a layout question, not a motion one). Standing
  *in* each other is a layout error, though: `World.layout_collisions` lists the robot's base
  links and the part that reach into the table by more than LAYOUT_TOLERANCE.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from itertools import combinations, pairwise
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, SimulationError
from ..geometry.quaternion import matrix_to_quaternion, wxyz_to_xyzw

if TYPE_CHECKING:
    import trimesh

    from ..parts.mesh import MeshArrays
    from ..robot.cell import Cell
    from ..robot.motion import Trajectory


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence what PyBullet's C side prints on fds 1 and 2 (its banner, URDF warnings)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C stdio buffers, before the fds are restored
        for fd, copy in enumerate(saved, start=1):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


with _quiet():
    import pybullet as pb

PART = "part"
TABLE = "table"
# Static bodies may touch (a part resting on the table, a robot standing against it); deeper
# than this they stand in each other, m.
LAYOUT_TOLERANCE = 1e-4
DEFAULT_MARGIN = 0.005
SCAN_COLOUR = (0.1, 0.7, 0.2)
TRANSIT_COLOUR = (0.6, 0.6, 0.6)
COLLISION_COLOUR = (0.9, 0.1, 0.1)
MAX_DEBUG_LINES = 2000
# Search distance of the distance probes (primitives: a long one costs no more than a short one).
PROBE_DISTANCE = 0.25
# Faces per tile of the part's collision mesh: an exact query then costs ~1 ms at most.
TILE_FACES = 500
# A turntable's turn is asked at least every this much travel of its farthest carried point, m:
# a fifth of the default margin, about what a flight's samples move at 0.25 m/s every 4 ms.
TURN_STEP = 1e-3


def has_display() -> bool:
    """True where PyBullet's window can open (on Linux: an X11 or Wayland display is set)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def require_display() -> None:
    """Refuse --gui, with what to do instead, where no window can open."""
    if not has_display():
        raise InputError("--gui needs a display and none is set (DISPLAY is empty); run "
                         "without --gui for the headless check", stage="sim")


@dataclass(frozen=True, eq=False)
class Collisions:
    """Clearance violations found along a sequence of joint samples, the closest per pair.

    sample : (m,) int, index of the joint sample.
    body_a, body_b : (m,) str, robot link names, "part" or "table".
    distance : (m,) float, clearance, m (negative: penetration).
    where : (m, 3) float, the closest point on body_a, robot base frame, m.
    """

    sample: np.ndarray
    body_a: np.ndarray
    body_b: np.ndarray
    distance: np.ndarray
    where: np.ndarray

    def __len__(self) -> int:
        return len(self.sample)


@dataclass(frozen=True, eq=False)
class TurnCheck:
    """A turn's clearance (World.check_turn).

    radius : the carried bodies' farthest distance from the axis, m.
    step : the finest angle between two asked angles, rad (TURN_STEP at `radius`).
    contacts : (body_a, body_b, first angle, least clearance m, its angle) of each pair
        closer than the margin: the first angle it is, and where it comes closest (rad), in
        the order of the turn.
    """

    radius: float
    step: float
    contacts: tuple[tuple[str, str, float, float, float], ...]


@dataclass(frozen=True)
class _Pair:
    """A robot link and another body (or link) whose clearance is checked.

    probe, probe_link : what is queried for the distance bound: the pair itself where its query
        is exact (primitives), else a convex hull of the other body (the part's bounding box).
    joints : (6,) bool, the joints whose motion changes the pair's distance (those between the
        two links; for a static body, all joints carrying the link).
    """

    link: int
    body: int
    other_link: int
    other_name: str
    probe: int
    probe_link: int
    joints: tuple[bool, ...]

    @property
    def exact(self) -> bool:
        return self.probe == self.body


def mesh_tiles(vertices: np.ndarray, faces: np.ndarray, max_faces: int = TILE_FACES
               ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Split a triangle mesh into tiles on a grid over its x-y extent, by face centroid.

    vertices : (v, 3), faces : (f, 3) int -> the face indices of each tile (about max_faces
    where the faces spread evenly) and the lowest and highest corners (t, 3) of each tile's
    axis-aligned box (`tile_mesh` makes a tile's own mesh).
    """
    # Coordinate by coordinate, corner by corner, one (f,) array at a time: this runs at the
    # peak of a large part's simulation (a million faces' (f, 3, 3) corners are 72 MB), and
    # reductions over the middle axis of (f, 3, 3) are ten times slower.
    def centroid(axis: int) -> np.ndarray:
        column = vertices[:, axis]
        out = column[faces[:, 0]]
        out += column[faces[:, 1]]
        out += column[faces[:, 2]]
        out /= 3.0
        return out

    cx, cy = centroid(0), centroid(1)
    lo, hi = np.array([cx.min(), cy.min()]), np.array([cx.max(), cy.max()])
    size = np.maximum(hi - lo, 1e-9)
    n_tiles = max(1, int(np.ceil(len(faces) / max_faces)))
    nx = max(1, round(np.sqrt(n_tiles * size[0] / size[1])))
    ny = max(1, int(np.ceil(n_tiles / nx)))
    cell = np.minimum((nx * (cx - lo[0]) / size[0]).astype(int), nx - 1)
    del cx
    cell *= ny
    cell += np.minimum((ny * (cy - lo[1]) / size[1]).astype(int), ny - 1)
    del cy
    # One stable sort, then each tile's faces in their order: a mask per tile over every face
    # would cost tiles x faces.
    order = np.argsort(cell, kind="stable")
    starts = np.r_[0, np.flatnonzero(np.diff(cell[order])) + 1]
    del cell
    # Each tile's box from its faces' own boxes, reduced over the sorted runs at once.
    corners = [faces[order, k] for k in range(3)]
    boxes = np.empty((2, len(starts), 3))
    for side, extreme in enumerate((np.minimum, np.maximum)):
        for axis in range(3):
            column = vertices[:, axis]
            box = column[corners[0]]
            extreme(box, column[corners[1]], out=box)
            extreme(box, column[corners[2]], out=box)
            boxes[side, :, axis] = extreme.reduceat(box, starts)
    return np.split(order, starts[1:]), boxes[0], boxes[1]


def tile_mesh(vertices: np.ndarray, faces: np.ndarray, share: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The mesh of the faces `share` (a tile of `mesh_tiles`): its own vertices (v_i, 3) and
    faces (f_i, 3) indexing them."""
    used, local = np.unique(faces[share], return_inverse=True)
    return vertices[used], local.reshape(-1, 3)


def _rigid_root(link: int, parents: dict[int, int], fixed: set[int]) -> int:
    """The first link up the tree from `link` that a moving joint carries (-1: the base)."""
    while link in fixed:
        link = parents[link]
    return link


def _matrix(pose: tuple[Sequence[float], Sequence[float]]) -> np.ndarray:
    """PyBullet position and quaternion xyzw -> (4, 4)."""
    T = np.eye(4)
    T[:3, :3] = np.array(pb.getMatrixFromQuaternion(pose[1])).reshape(3, 3)
    T[:3, 3] = pose[0]
    return T


def _pose(T: np.ndarray) -> tuple[list[float], list[float]]:
    """(4, 4) -> PyBullet position and quaternion xyzw."""
    T = np.asarray(T, dtype=float)
    q = wxyz_to_xyzw(matrix_to_quaternion(T[:3, :3]))
    return [float(x) for x in T[:3, 3]], [float(x) for x in q]


class World:
    """The cell in PyBullet, as a context manager.

    cell : the robot, the part's placement and the table.
    part_mesh : the part in its own frame, metres: anything with `vertices` and `faces`, which
        the world only reads (Surface.mesh_arrays()); None for an empty cell.
    gui : open PyBullet's window (needs a display) instead of the headless DIRECT mode.

    Inside the `with` block, `client` is the PyBullet physics client id and `robot_id`,
    `part_id`, `table_id` the body ids. Headless, `part_id` has no shape: the part's geometry
    lies in the clearance check's helper bodies (its box and mesh tiles).
    """

    def __init__(self, cell: Cell, part_mesh: trimesh.Trimesh | MeshArrays | None = None, *,
                 gui: bool = False) -> None:
        if gui:
            require_display()
        self.cell = cell
        self.gui = gui
        # Its vertices and faces only: the mesh's face normals and caches (a million faces'
        # normals are 24 MB) are not kept alive for the world's life.
        self._part_arrays = None if part_mesh is None else (
            np.asarray(part_mesh.vertices, dtype=float), np.asarray(part_mesh.faces, dtype=int))
        self.client = -1
        self._radii: dict[tuple[bytes, tuple[int, ...]], float] = {}

    # --- life cycle ------------------------------------------------------------------------

    def __enter__(self) -> World:
        with _quiet():
            self.client = pb.connect(pb.GUI if self.gui else pb.DIRECT)
        if self.client < 0:
            raise SimulationError("PyBullet could not connect", stage="sim")
        try:
            self._load()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.client >= 0:
            if pb.isConnected(physicsClientId=self.client):
                pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def _load(self) -> None:
        cid = self.client
        if self.gui:
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0, physicsClientId=cid)
            pb.resetDebugVisualizerCamera(1.6, 45.0, -30.0,
                                          self.cell.base_T_part[:3, 3].tolist(),
                                          physicsClientId=cid)
        urdf = str(self.cell.robot.urdf_path)
        try:
            with _quiet():
                self.robot_id = pb.loadURDF(urdf, useFixedBase=True, physicsClientId=cid)
        except pb.error as exc:
            raise SimulationError(f"PyBullet cannot load {urdf}: {exc}", stage="sim") from None
        self.link_names = {-1: pb.getBodyInfo(self.robot_id, physicsClientId=cid)[0].decode()}
        parents: dict[int, int] = {}
        fixed: set[int] = set()
        self.joint_indices: list[int] = []
        for j in range(pb.getNumJoints(self.robot_id, physicsClientId=cid)):
            info = pb.getJointInfo(self.robot_id, j, physicsClientId=cid)
            self.link_names[j] = info[12].decode()
            parents[j] = info[16]
            if info[2] == pb.JOINT_FIXED:
                fixed.add(j)
            else:
                self.joint_indices.append(j)
        if len(self.joint_indices) != 6:
            raise SimulationError(f"{urdf} has {len(self.joint_indices)} moving joints, "
                                  "expected 6", stage="sim")
        self.link_index = {name: i for i, name in self.link_names.items()}
        self._base_pose0 = pb.getBasePositionAndOrientation(self.robot_id, physicsClientId=cid)
        self.bodies = {self.robot_id: "robot"}
        self.part_id = self._add_part() if self._part_arrays is not None else None
        self.table_id = self._add_box(TABLE, self.cell.table_size, self.cell.base_T_table)
        self.obstacle_ids = [self._add_obstacle(o) for o in self.cell.obstacles]
        self._mesh_offset = self._calibrate_mesh_offset()
        self._parents = parents
        self._self_pairs, self.allowed_pairs = self._self_collision_pairs(parents, fixed)
        self._fixed_to_base = {link for link in self.link_names
                               if _rigid_root(link, parents, fixed) == -1}
        if self.cell.track is None:  # on a track the base moves along the table: checked
            self.allowed_pairs += [(self.link_names[link], TABLE)
                                   for link in self._fixed_to_base]
        if self.part_id is not None:
            self.allowed_pairs.append((PART, TABLE))
        self.layout_collisions = self._layout_collisions()
        self._pairs = self._checked_pairs()
        levers = self._levers()
        # A pair no joint moves (e.g. two links on the base) keeps its distance: never re-asked.
        self._reach = np.array([max(self._pair_reach(p, levers), 1e-12) for p in self._pairs])

    def _add_body(self, name: str, shape: int, visual: int,
                  pose: tuple[list[float], list[float]]) -> int:
        """A static body of `shape` at `pose` (`_pose` of its base_T_body)."""
        pos, orn = pose
        body = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape,
                                  baseVisualShapeIndex=visual, basePosition=pos,
                                  baseOrientation=orn, physicsClientId=self.client)
        self.bodies[body] = name
        return body

    def _add_part(self) -> int:
        cid = self.client
        vertices, faces = self._part_arrays
        # Headless, the part body only names the part: no query reads its geometry (the
        # clearance check asks the helpers below, the laser casts in scenes of its own), and
        # a concave shape of the whole mesh costs a third of the world's creation. The
        # window shows it, so there it is the whole mesh.
        shape, visual = -1, -1
        if self.gui:
            shape = self._mesh_shape(vertices, faces)
            visual = pb.createVisualShape(pb.GEOM_MESH, vertices=vertices.tolist(),
                                          indices=faces.ravel().tolist(),
                                          rgbaColor=[0.8, 0.7, 0.5, 1.0], physicsClientId=cid)
        # Every helper body shares the part's pose: converted to PyBullet's once, not per tile.
        pose = _pose(self.cell.base_T_part)
        part = self._add_body(PART, shape, visual, pose)
        # Clearance queries do not use `part`: a concave mesh query tests every triangle in the
        # link's bounding box (tens of ms on a fine mesh) and is only reliable within a small
        # search distance. They use a hierarchy instead: the part's bounding box (an exact,
        # cheap distance bound), then tiles of the mesh with their own boxes. A tile's mesh is
        # handed to PyBullet only when a query first comes within its box (`_tile_body`): most
        # plans never come near most tiles, and a million-face part's tiles took seconds and
        # half a gigabyte to create. Group 0 keeps these helpers out of rays and contacts;
        # getClosestPoints ignores groups.
        self._part_pose, self._part_vertices, self._part_faces = pose, vertices, faces
        self._part_box = self._add_helper(
            self._box_shape(vertices.min(axis=0), vertices.max(axis=0)), pose)
        shares, box_lo, box_hi = mesh_tiles(vertices, faces)
        self._tile_faces = shares
        self._tile_boxes = [self._add_helper(self._box_shape(lo, hi), pose)
                            for lo, hi in zip(box_lo, box_hi, strict=True)]
        self._tile_bodies: dict[int, int] = {}
        return part

    def _tile_body(self, k: int) -> int:
        """The helper body of tile k's mesh, made on first use."""
        if k not in self._tile_bodies:
            v, f = tile_mesh(self._part_vertices, self._part_faces, self._tile_faces[k])
            self._tile_bodies[k] = self._add_helper(self._mesh_shape(v, f), self._part_pose)
        return self._tile_bodies[k]

    def _tiles_near(self, body: int, link: int, distance: float) -> list[int]:
        """The part's tiles (their mesh bodies) whose boxes come within `distance` of `body`'s
        `link`: no face of the others does."""
        return [self._tile_body(k) for k, box in enumerate(self._tile_boxes)
                if pb.getClosestPoints(body, box, distance, link, -1,
                                       physicsClientId=self.client)]

    def _calibrate_mesh_offset(self) -> float:
        """How much shorter than the truth PyBullet reports distances to a triangle mesh, m.

        Bullet's convex-triangle algorithm loses a collision margin (1 mm in PyBullet 3.2 for
        the boxes and cylinders the robot is made of; spheres are exact): measured here on a
        square of two triangles and a box at a known height, then added back.
        """
        cid = self.client
        square = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
        mesh = self._mesh_shape(square - [0.0, 0.0, 10.0], np.array([[0, 1, 2], [0, 2, 3]]))
        box = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.1, 0.1, 0.1],
                                      physicsClientId=cid)
        bodies = [pb.createMultiBody(0.0, shape, basePosition=[0.0, 0.0, z],
                                     physicsClientId=cid)
                  for shape, z in ((mesh, 0.0), (box, -9.8))]
        d = min(c[8] for c in pb.getClosestPoints(*bodies, 0.5, physicsClientId=cid))
        for body in bodies:
            pb.removeBody(body, physicsClientId=cid)
        return 0.1 - d

    def _mesh_shape(self, vertices: np.ndarray, faces: np.ndarray) -> int:
        # A concave triangle mesh, not the convex hull PyBullet would otherwise make of it.
        return pb.createCollisionShape(pb.GEOM_MESH, vertices=vertices.tolist(),
                                       indices=faces.ravel().tolist(),
                                       flags=pb.GEOM_FORCE_CONCAVE_TRIMESH,
                                       physicsClientId=self.client)

    def _box_shape(self, lo: np.ndarray, hi: np.ndarray) -> int:
        """An axis-aligned box (part frame) from corner `lo` to `hi`, centred on the shape's
        origin."""
        return pb.createCollisionShape(pb.GEOM_BOX, halfExtents=(0.5 * (hi - lo)).tolist(),
                                       collisionFramePosition=(0.5 * (lo + hi)).tolist(),
                                       physicsClientId=self.client)

    def _add_helper(self, shape: int, pose: tuple[list[float], list[float]]) -> int:
        body = self._add_body(PART, shape, -1, pose)
        pb.setCollisionFilterGroupMask(body, -1, 0, 0, physicsClientId=self.client)
        return body

    def _add_box(self, name: str, size: Sequence[float], base_T_box: np.ndarray) -> int:
        cid = self.client
        half = [0.5 * float(x) for x in size]
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        visual = -1
        if self.gui:
            visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half,
                                          rgbaColor=[0.45, 0.45, 0.5, 1.0], physicsClientId=cid)
        return self._add_body(name, shape, visual, _pose(base_T_box))

    def _add_obstacle(self, obstacle) -> int:
        """A cell file's obstacle: its box, or its mesh's convex hull (a conservative bound of a
        concave one: what is clear of the hull is clear of the body)."""
        if obstacle.size is not None:
            return self._add_box(obstacle.name, obstacle.size, obstacle.base_T)
        cid = self.client
        vertices = np.asarray(obstacle.vertices, dtype=float).tolist()
        shape = pb.createCollisionShape(pb.GEOM_MESH, vertices=vertices, physicsClientId=cid)
        visual = -1
        if self.gui:
            visual = pb.createVisualShape(pb.GEOM_MESH, vertices=vertices,
                                          indices=np.asarray(obstacle.faces).ravel().tolist(),
                                          rgbaColor=[0.6, 0.3, 0.3, 1.0], physicsClientId=cid)
        return self._add_body(obstacle.name, shape, visual, _pose(obstacle.base_T))

    def _self_collision_pairs(self, parents: dict[int, int], fixed: set[int]
                              ) -> tuple[list[tuple[int, int]], list[tuple[str, str]]]:
        """Robot link pairs to check, and those allowed because they touch at zero."""
        cid = self.client

        root = {link: _rigid_root(link, parents, fixed) for link in self.link_names}
        self._with_shape = [link for link in self.link_names
                            if pb.getCollisionShapeData(self.robot_id, link, physicsClientId=cid)]
        candidates = []
        for a, b in combinations(sorted(self._with_shape), 2):
            ra, rb = root[a], root[b]
            if ra == rb or parents.get(ra) == rb or parents.get(rb) == ra:
                continue
            candidates.append((a, b))
        self.set_joints(np.zeros(6))
        checked, allowed = [], []
        for a, b in candidates:
            if pb.getClosestPoints(self.robot_id, self.robot_id, DEFAULT_MARGIN, a, b,
                                   physicsClientId=cid):
                allowed.append((self.link_names[a], self.link_names[b]))
            else:
                checked.append((a, b))
        return checked, allowed

    def _layout_collisions(self) -> list[dict]:
        """The static bodies that stand in each other: a base link or the part reaching into
        the table or an obstacle (penetration beyond LAYOUT_TOLERANCE), as report events, mm in
        the base frame."""
        cid = self.client
        found = []
        queries = [(self.robot_id, link, self.link_names[link]) for link in self._fixed_to_base
                   if link in self._with_shape]
        statics = [self.table_id, *self.obstacle_ids]
        pairs = [(body, link, name, other) for body, link, name in queries for other in statics]
        if self.part_id is not None:  # only a tile whose box touches a static body can reach in
            pairs += [(tile, -1, PART, other) for other in statics
                      for tile in self._tiles_near(other, -1, 0.0)]
        for body, link, name, other in pairs:
            points = pb.getClosestPoints(body, other, 0.0, link, -1, physicsClientId=cid)
            depth = min((c[8] for c in points), default=0.0)
            if name == PART:
                depth += self._mesh_offset
            if depth < -LAYOUT_TOLERANCE:
                where = min(points, key=lambda c: c[8])[5]
                found.append({"bodies": [name, self.bodies[other]], "layout": True,
                              "min_clearance_mm": round(depth * 1e3, 3),
                              "where_mm": [round(float(v) * 1e3, 3) for v in where]})
        worst: dict[tuple[str, str], dict] = {}
        for event in found:  # the part's tiles: one event per body, the deepest
            key = tuple(event["bodies"])
            if key not in worst or event["min_clearance_mm"] < worst[key]["min_clearance_mm"]:
                worst[key] = event
        return sorted(worst.values(), key=lambda e: e["min_clearance_mm"])

    def _checked_pairs(self) -> list[_Pair]:
        """Every pair the clearance check looks at, with the probe that bounds its distance."""
        robot = self.robot_id
        carried = {link: self._carrying_joints(link) for link in self.link_names}
        pairs = [_Pair(a, robot, b, self.link_names[b], robot, b,
                       tuple(carried[a] ^ carried[b])) for a, b in self._self_pairs]
        # On a track the base's own links move too.
        moving = [link for link in self._with_shape
                  if link not in self._fixed_to_base or self.cell.track is not None]
        pairs += [_Pair(a, self.table_id, -1, TABLE, self.table_id, -1, tuple(carried[a]))
                  for a in moving]
        pairs += [_Pair(a, body, -1, self.bodies[body], body, -1, tuple(carried[a]))
                  for body in self.obstacle_ids for a in moving]
        if self.part_id is not None:
            pairs += [_Pair(a, self.part_id, -1, PART, self._part_box, -1, tuple(carried[a]))
                      for a in self._with_shape]
        return pairs

    def _carrying_joints(self, link: int) -> np.ndarray:
        """(6,) bool: the moving joints between the base and `link`."""
        carried = np.zeros(6, dtype=bool)
        while link >= 0:
            if link in self.joint_indices:
                carried[self.joint_indices.index(link)] = True
            link = self._parents[link]
        return carried

    def _levers(self) -> dict[tuple[int, int], float]:
        """Upper bounds, m, of the distance from joint j's axis to any point of link L.

        -> {(L, j): bound} for every moving joint j carrying L: the lengths between link frame
        origins from j down to L (fixed in their parents' frames, whatever the joints) plus the
        largest extent of L's collision geometry around its own frame. A rotation dq of joint j
        moves no point of L by more than bound x |dq|.
        """
        cid = self.client
        self.set_joints(np.zeros(6))
        origin = {link: self.link_pose(self.link_names[link])[:3, 3] for link in self.link_names}
        extent = {}
        for link in self.link_names:
            lo, hi = (np.array(c) for c in pb.getAABB(self.robot_id, link, physicsClientId=cid))
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                for z in (lo[2], hi[2])])
            extent[link] = float(np.linalg.norm(corners - origin[link], axis=1).max())
        levers = {}
        for link in self.link_names:
            length, node = 0.0, link
            while node >= 0:
                if node in self.joint_indices:
                    levers[(link, node)] = length + extent[link]
                parent = self._parents[node]
                length += float(np.linalg.norm(origin[node] - origin[parent]))
                node = parent
        return levers

    def _pair_reach(self, pair: _Pair, levers: dict[tuple[int, int], float]) -> float:
        """How far, at most, pair's moving side moves per radian of its joints' L1 travel."""
        joints = [self.joint_indices[j] for j in np.flatnonzero(pair.joints)]
        sides = [pair.link] + ([pair.other_link] if pair.body == self.robot_id else [])
        return max((levers.get((side, j), 0.0) for side in sides for j in joints), default=0.0)

    # --- state -----------------------------------------------------------------------------

    def set_joints(self, q: np.ndarray) -> None:
        """q : (6,) joint angles, rad."""
        pb.resetJointStatesMultiDof(self.robot_id, self.joint_indices,
                                    [[float(a)] for a in q], physicsClientId=self.client)

    def set_track(self, position: float) -> None:
        """Stand the robot's base at `position` (m) along the cell's track (its frame is the
        base frame at position 0, where every body of the world is placed)."""
        pos, orn = self._base_pose0
        moved = np.asarray(pos) + float(position) * self.cell.track.direction
        pb.resetBasePositionAndOrientation(self.robot_id, moved.tolist(), orn,
                                           physicsClientId=self.client)

    def link_pose(self, name: str) -> np.ndarray:
        """(4, 4) pose of a robot link (its URDF link frame) in the base frame, current joints."""
        cid = self.client
        index = self.link_index[name]
        if index == -1:
            # PyBullet places a base by its inertial frame: step back to the URDF link frame.
            pos, orn = pb.getBasePositionAndOrientation(self.robot_id, physicsClientId=cid)
            local = pb.getDynamicsInfo(self.robot_id, -1, physicsClientId=cid)[3:5]
            pos, orn = pb.multiplyTransforms(pos, orn, *pb.invertTransform(*local))
        else:
            pos, orn = pb.getLinkState(self.robot_id, index, computeForwardKinematics=True,
                                       physicsClientId=cid)[4:6]
        return _matrix((pos, orn))

    # --- clearance -------------------------------------------------------------------------

    def check_collisions(self, q_samples: np.ndarray, margin: float = DEFAULT_MARGIN,
                         track: np.ndarray | None = None) -> Collisions:
        """Clearance violations at each joint sample, the closest point per sample and pair.

        q_samples : (n, 6) rad; rows with NaN are skipped (no configuration to check).
        margin : required clearance, m.
        track : (n,) the track's position at each sample, m (a cell with a track), or None.

        Conservative advancement keeps this fast without missing anything. travel[m, k] is the
        L1 travel of pair k's joints from the first sample to sample m; relative to the other
        side of the pair no point moves more than reach x travel, and a signed distance changes
        no faster than the points move. So a pair found d >= margin apart cannot violate the
        margin before travel has grown by (d - margin) / reach, and a pair found d < margin
        apart still violates it until travel has grown by (margin - d) / reach: PyBullet is
        only asked again after that (those samples are reported with the bound as distance and
        the last queried point as `where`), and joints are set only where some pair is due.
        """
        if not margin >= 0:
            raise InputError(f"clearance margin must be >= 0 m, got {margin}", stage="sim")
        cid, robot = self.client, self.robot_id
        q_samples = np.asarray(q_samples, dtype=float).reshape(-1, 6)
        mask = np.array([pair.joints for pair in self._pairs], dtype=float).T  # (6, P)
        reach = self._reach
        if track is not None:
            # The track is a 7th joint of lever 1 (it moves every robot point by its own
            # travel) for every pair of a robot link and a body that stands still.
            q_samples = np.column_stack([q_samples, np.asarray(track, dtype=float)])
            static = np.array([p.body != robot for p in self._pairs], dtype=float)
            mask = np.vstack([mask, static])
            reach = np.maximum(reach, static)
        rows = np.flatnonzero(np.isfinite(q_samples).all(axis=1))
        steps = np.abs(np.diff(q_samples[rows], axis=0)) @ mask
        travel = np.vstack([np.zeros((1, len(self._pairs))), np.cumsum(steps, axis=0)])
        due = np.zeros(len(self._pairs), dtype=int)
        hits: list[tuple[int, int, int, float, Sequence[float]]] = []  # pair, rows r0:r1, d, at
        r = 0
        while r < len(rows):
            self.set_joints(q_samples[rows[r], :6])
            if track is not None:
                self.set_track(q_samples[rows[r], 6])
            for k in np.flatnonzero(due <= r).tolist():
                pair = self._pairs[k]
                closest = min(((c[8], c[5]) for c in pb.getClosestPoints(
                    robot, pair.probe, PROBE_DISTANCE, pair.link, pair.probe_link,
                    physicsClientId=cid)), default=(PROBE_DISTANCE, None))
                if not pair.exact and closest[0] < margin:
                    # A mesh query bounds nothing beyond its search distance: ask again next.
                    closest = self._part_closest(pair.link, margin) or (margin, None)
                d = closest[0]
                gap = (d - margin) / reach[k]
                until = int(np.searchsorted(travel[:, k], travel[r, k] + abs(gap), side="left"))
                due[k] = max(r + 1, until)
                if d < margin:
                    hits.append((k, r, due[k], d, closest[1]))
            r = int(due.min())
        if track is not None:
            self.set_track(0.0)
        return self._collisions(hits, rows, travel, reach)

    def _collisions(self, hits: list[tuple[int, int, int, float, Sequence[float]]],
                    rows: np.ndarray, travel: np.ndarray, reach: np.ndarray) -> Collisions:
        """Expand the violation runs of check_collisions into per-sample rows, sorted."""
        out: list[tuple[int, str, str, float, Sequence[float]]] = []
        for k, r0, r1, d, where in hits:
            pair = self._pairs[k]
            bound = d + reach[k] * (travel[r0:r1, k] - travel[r0, k])
            out += [(int(rows[r]), self.link_names[pair.link], pair.other_name, float(b), where)
                    for r, b in zip(range(r0, r1), bound, strict=True)]
        out.sort(key=lambda h: (h[0], h[1], h[2]))
        return Collisions(
            sample=np.array([h[0] for h in out], dtype=int),
            body_a=np.array([h[1] for h in out], dtype=object),
            body_b=np.array([h[2] for h in out], dtype=object),
            distance=np.array([h[3] for h in out], dtype=float),
            where=np.array([h[4] for h in out], dtype=float).reshape(-1, 3))

    def _part_closest(self, link: int, margin: float, body: int | None = None
                      ) -> tuple[float, Sequence[float]] | None:
        """The closest point of a robot link (or of `link` of another `body`) to the part's
        mesh tiles within `margin`, as (distance, point on the link), or None."""
        cid = self.client
        body = self.robot_id if body is None else body
        found = [(c[8] + self._mesh_offset, c[5]) for tile in self._tiles_near(body, link, margin)
                 for c in pb.getClosestPoints(body, tile, margin - self._mesh_offset, link, -1,
                                              physicsClientId=cid)]
        return min(found, default=None)

    # --- a turntable's turn -----------------------------------------------------------------

    def check_turn(self, q: np.ndarray, base_T_axis: np.ndarray, start: float, end: float,
                   margin: float, carried: Sequence[str] = (), track: float | None = None
                   ) -> TurnCheck:
        """The clearance of a turn of what the turntable carries (the part, its table, the
        obstacles named in `carried`) about the +Z axis of base_T_axis (4, 4), from `start`
        to `end` rad (relative to where the world placed them), the robot standing at joints
        q (6,) (and `track`): robot links against the carried bodies, the carried bodies
        against the other obstacles.

        The same conservative advancement as check_collisions: no carried point moves more
        than R |d angle| (R its farthest distance from the axis), so a pair found d apart is
        asked again only once the turn has moved its farthest point by d - margin, and never
        less than TURN_STEP: at most a clearance TURN_STEP under the margin can pass between
        two asked angles, never a contact of a margin above TURN_STEP. The carried bodies are
        put back where they were."""
        if not margin >= 0:
            raise InputError(f"clearance margin must be >= 0 m, got {margin}", stage="sim")
        cid, robot = self.client, self.robot_id
        axis = np.asarray(base_T_axis, dtype=float)
        obstacles = dict(zip((o.name for o in self.cell.obstacles), self.obstacle_ids,
                             strict=True))
        moving = [self.table_id, *(obstacles[name] for name in carried)]
        still = [body for name, body in obstacles.items() if name not in carried]
        # The carried bodies are back where they were after every turn: one radius per axis.
        key = (axis.tobytes(), tuple(moving))
        if key not in self._radii:
            self._radii[key] = self._carried_radius(axis, moving)
        radius = max(self._radii[key], TURN_STEP)
        step = TURN_STEP / radius
        n = max(1, math.ceil(abs(end - start) / step))
        angles = np.linspace(start, end, n + 1)
        # (body, link, other, other link): each checked pair; the part through its box.
        pairs = [(robot, link, other, -1) for link in self._with_shape for other in moving]
        pairs += [(body, -1, other, -1) for body in moving for other in still]
        if self.part_id is not None:
            pairs += [(robot, link, self._part_box, -1) for link in self._with_shape]
            pairs += [(other, -1, self._part_box, -1) for other in still]
        self.set_joints(q)
        if track is not None:
            self.set_track(track)
        # The robot and the still obstacles turned back about the axis, rather than the part
        # and its hundreds of clearance helpers turned on: the same distances.
        loaded = {body: _matrix(pb.getBasePositionAndOrientation(body, physicsClientId=cid))
                  for body in (robot, *still)}
        unturn = np.linalg.inv(axis)
        due = np.zeros(len(pairs), dtype=int)
        first: dict[tuple[str, str], tuple[float, float, float]] = {}
        try:
            i = 0
            while i <= n:
                self._turn_to(axis, unturn, float(angles[i]), loaded)
                for k in np.flatnonzero(due <= i).tolist():
                    body, link, other, other_link = pairs[k]
                    d = min((c[8] for c in pb.getClosestPoints(
                        body, other, PROBE_DISTANCE, link, other_link, physicsClientId=cid)),
                        default=PROBE_DISTANCE)
                    if other == getattr(self, "_part_box", None) and d < margin:
                        d = (self._part_closest(link, margin, body) or (margin, None))[0]
                    if d < margin:  # followed at every angle: its first and its worst
                        names = (self._body_name(body, link), self._body_name(other, other_link))
                        at, worst, worst_at = first.get(names, (angles[i], d, angles[i]))
                        first[names] = ((at, d, float(angles[i])) if d <= worst
                                        else (at, worst, worst_at))
                        due[k] = i + 1
                    else:
                        due[k] = i + max(1, int((d - margin) / TURN_STEP))
                i = int(due.min())
        finally:
            self._turn_to(axis, unturn, 0.0, loaded)
            if track is not None:
                self.set_track(0.0)
        # `first` took each pair as the turn first brought it under the margin: in turn order.
        return TurnCheck(radius, step,
                         tuple((a, b, float(at), d, worst_at)
                               for (a, b), (at, d, worst_at) in first.items()))

    def _body_name(self, body: int, link: int) -> str:
        return self.link_names[link] if body == self.robot_id else self.bodies[body]

    def _carried_radius(self, axis: np.ndarray, moving: Sequence[int]) -> float:
        """The farthest distance from the axis (+Z of `axis`) of a point of the part or of the
        `moving` bodies' boxes, m."""
        cid = self.client
        points = [np.asarray(pb.getAABB(body, physicsClientId=cid)) for body in moving]
        corners = [np.array([[x, y, z] for x in box[:, 0] for y in box[:, 1] for z in box[:, 2]])
                   for box in points]
        if self.part_id is not None:
            T = self.cell.base_T_part
            corners.append(self._part_vertices @ T[:3, :3].T + T[:3, 3])
        local = np.vstack(corners) - axis[:3, 3]
        along = local @ axis[:3, 2]
        return float(np.sqrt(np.max(np.sum(local**2, axis=1) - along**2)))

    def _turn_to(self, axis: np.ndarray, unturn: np.ndarray, angle: float,
                 loaded: dict[int, np.ndarray]) -> None:
        """Stand the `loaded` bodies (the robot, the obstacles that stand still) turned by
        -`angle` about the axis from where they were: the carried bodies turned by `angle`.
        unturn : the inverse of `axis`, once per turn."""
        c, s = math.cos(angle), math.sin(angle)
        back = np.eye(4)
        back[:2, :2] = [[c, s], [-s, c]]
        motion = axis @ back @ unturn
        for body, T in loaded.items():
            pos, orn = _pose(motion @ T)
            pb.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=self.client)

    # --- the window ------------------------------------------------------------------------

    def draw_path(self, trajectory: Trajectory) -> None:
        """Draw the laser frame's path (scan green, transit grey) in the window."""
        T = np.asarray(self.cell.base_T_part, dtype=float)
        xyz = trajectory.tcp[:, :3] @ T[:3, :3].T + T[:3, 3]
        # Each debug line is a round trip to the window: a few thousand keep it responsive.
        keep = np.unique(np.r_[np.arange(0, len(xyz), max(1, len(xyz) // MAX_DEBUG_LINES)),
                               len(xyz) - 1])
        for a, b in pairwise(keep):
            colour = SCAN_COLOUR if trajectory.kind[a] == "scan" else TRANSIT_COLOUR
            pb.addUserDebugLine(xyz[a].tolist(), xyz[b].tolist(), colour, lineWidth=2.0,
                                physicsClientId=self.client)

    def mark(self, points: np.ndarray, colour: Sequence[float] = COLLISION_COLOUR,
             size: float = 0.02) -> None:
        """Draw a small cross at each point (m, 3), robot base frame (collisions, say)."""
        for p in np.asarray(points, dtype=float).reshape(-1, 3)[:MAX_DEBUG_LINES // 3]:
            for axis in np.eye(3) * size / 2:
                pb.addUserDebugLine((p - axis).tolist(), (p + axis).tolist(), list(colour),
                                    lineWidth=3.0, physicsClientId=self.client)

    def play(self, trajectory: Trajectory, speed: float = 1.0) -> None:
        """Move the robot along the trajectory at `speed` times real time."""
        start = time.perf_counter()
        for k, q in enumerate(trajectory.q):
            if not pb.isConnected(physicsClientId=self.client):
                return
            if np.isfinite(q).all():
                self.set_joints(q)
                if trajectory.track is not None:
                    self.set_track(trajectory.track[k])
            lag = trajectory.t[k] / speed - (time.perf_counter() - start)
            if lag > 0:
                time.sleep(lag)

    def wait_closed(self) -> None:
        """Block until the user closes the window."""
        while pb.isConnected(physicsClientId=self.client):
            time.sleep(0.1)
