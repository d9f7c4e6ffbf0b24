"""A cell file (`--cell cell.toml`): the robot, where the part sits, the obstacles beside it, the
tracker and the clearance margin, so that a run can be repeated from one file (docs/cells.md).

Poses are "x,y,z,roll,pitch,yaw" in mm and degrees (extrinsic X-Y-Z, as `--part-pose`), in the
cell's frame, which is the robot base frame unless `[robot] base_pose` places the robot in it.
An obstacle given with `frame = "seat"` is fixed to the part's seat (a clamp, a fixture on the
table) and moves with it when `twin place` searches; `frame = "cell"` (the default) stands still
(a fence, a column). Every problem of a file is reported at once, each with its line.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .axes import KEYS, AxisSpec, read_axes
from .cell import parse_pose

SCHEMA = "twin.cell/1"
TOP_KEYS = {"robot", "part", "obstacle", "axis", "scanner", "tracker", "check"}
SECTION_KEYS = {
    "robot": {"name", "file", "base_pose"},
    "part": {"pose"},
    "obstacle": {"name", "box_mm", "mesh", "unit", "pose", "frame"},
    "axis": KEYS,
    "scanner": {"name"},
    "tracker": {"pose", "position_mm", "look_at_mm"},
    "check": {"margin_mm"},
}
FRAMES = ("cell", "seat")
MAX_OBSTACLES = 200
MAX_MARGIN_MM = 500.0


@dataclass(frozen=True, eq=False)
class ObstacleSpec:
    """A body of the cell, m.

    frame_T_obstacle : (4, 4), the box's centre (or the mesh's origin) in `frame`'s frame: the
        robot base ("cell", after base_pose) or the part's seat ("seat").
    size : (3,) box edges, or None for a mesh; vertices (n, 3), faces (m, 3) for a mesh (m).
    """

    name: str
    frame: str
    frame_T_obstacle: np.ndarray
    size: np.ndarray | None = None
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        from .cell import format_pose

        out: dict[str, Any] = {"name": self.name, "frame": self.frame,
                               "pose": format_pose(self.frame_T_obstacle)}
        if self.size is not None:
            out["box_mm"] = [round(float(v) * 1e3, 6) for v in self.size]
        else:
            out["mesh_faces"] = len(self.faces)
        return out


@dataclass(frozen=True, eq=False)
class CellSpec:
    """What a cell file says; None where it is silent (the command's defaults apply)."""

    source: str
    robot: str | None
    base_T_cell: np.ndarray
    part_pose: str | None
    obstacles: tuple[ObstacleSpec, ...]
    scanner: str | None
    base_T_tracker: np.ndarray | None
    margin_mm: float | None
    text: str
    axes: tuple[AxisSpec, ...] = ()

    def axis(self, carries: str) -> AxisSpec | None:
        """The external axis carrying "robot" (a track) or "part" (a turntable), or None."""
        return next((a for a in self.axes if a.carries == carries), None)

    def in_base(self, cell_T: np.ndarray) -> np.ndarray:
        """A pose (4, 4) of the cell frame in the robot base frame."""
        return self.base_T_cell @ cell_T

    def to_dict(self) -> dict[str, Any]:
        """The file's content as report.json records it (the file itself is kept verbatim in
        `text`, so that a run can be repeated from its own output)."""
        return {"schema": SCHEMA, "source": self.source, "robot": self.robot,
                "part_pose": self.part_pose, "scanner": self.scanner,
                "margin_mm": self.margin_mm,
                "obstacles": [o.to_dict() for o in self.obstacles],
                "axes": [a.to_dict() for a in self.axes], "text": self.text}


def _line_of(text: str, key: str, nth: int = 0) -> int:
    """The line (1-based) where `key` is set or its table opens, the nth time; 0 if unknown."""
    pattern = re.compile(rf"^[ \t]*(\[\[?\s*{re.escape(key)}\s*\]\]?|{re.escape(key)}\s*=)", re.M)
    found = [text.count("\n", 0, m.start()) + 1 for m in pattern.finditer(text)]
    return found[nth] if nth < len(found) else (found[-1] if found else 0)


def read_cell(path: str | Path) -> CellSpec:
    """Read and check a cell file; every problem at once in one InputError."""
    from ..fileio import read_input

    path = Path(path)
    text = read_input(path, "cell file", "cell").decode("utf-8", errors="replace")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"cell file {path}: {exc}", stage="cell") from None
    problems: list[str] = []

    def bad(line: int, message: str) -> None:
        problems.append(f"line {line}: {message}" if line else message)

    for key in sorted(set(data) - TOP_KEYS):
        bad(_line_of(text, key), f"unknown key '{key}' (keys: {', '.join(sorted(TOP_KEYS))})")
    tables = {key: data.get(key, {}) for key in SECTION_KEYS if key not in ("obstacle", "axis")}
    for section, table in tables.items():
        if not isinstance(table, dict):
            bad(_line_of(text, section), f"'{section}' must be a table ([{section}])")
            tables[section] = {}
            continue
        for key in sorted(set(table) - SECTION_KEYS[section]):
            bad(_line_of(text, key), f"[{section}] unknown key '{key}' "
                                     f"(keys: {', '.join(sorted(SECTION_KEYS[section]))})")

    def pose(value: Any, where: str, line: int) -> np.ndarray | None:
        try:
            return parse_pose(value) if isinstance(value, str) else parse_pose(str(value))
        except InputError as exc:
            bad(line, f"{where}: {exc.message}")
            return None

    robot = tables["robot"]
    name = robot.get("name")
    if "name" in robot and "file" in robot:
        bad(_line_of(text, "file"), "[robot] takes name or file, not both")
    if "file" in robot:
        name = _robot_from_file(path.parent / str(robot["file"]), bad, _line_of(text, "file"))
    elif name is not None:
        name = _registered_robot(str(name), bad, _line_of(text, "name"))
    base_T_cell = np.eye(4)
    if "base_pose" in robot:
        cell_T_base = pose(robot["base_pose"], "[robot] base_pose", _line_of(text, "base_pose"))
        if cell_T_base is not None:
            base_T_cell = np.linalg.inv(cell_T_base)
    part_pose = tables["part"].get("pose")
    if part_pose is not None and str(part_pose).strip().lower() != "auto":
        pose(part_pose, "[part] pose", _line_of(text, "pose"))
    obstacles = _obstacles(data.get("obstacle", []), path, text, bad, pose)
    axes = read_axes(data.get("axis", []), lambda k: _line_of(text, "axis", k), bad, pose)
    tracker = _tracker(tables["tracker"], text, bad, pose)
    if tracker is not None:
        tracker = base_T_cell @ tracker
    margin = tables["check"].get("margin_mm")
    if margin is not None and not (isinstance(margin, int | float) and not isinstance(margin, bool)
                                   and 0 <= margin <= MAX_MARGIN_MM):
        bad(_line_of(text, "margin_mm"), f"[check] margin_mm must be a number in "
                                         f"0..{MAX_MARGIN_MM:g}, got {margin!r}")
    scanner = tables["scanner"].get("name")
    if problems:
        raise InputError(f"cell file {path}: " + "; ".join(problems), stage="cell")
    return CellSpec(str(path.resolve()), name, base_T_cell,
                    None if part_pose is None else str(part_pose), obstacles,
                    None if scanner is None else str(scanner), tracker,
                    None if margin is None else float(margin), text, axes)


def _tracker(table: dict, text: str, bad, pose) -> np.ndarray | None:
    """[tracker]: a pose, or position_mm and look_at_mm (its view axis aimed there, level)."""
    line = _line_of(text, "tracker")
    if "pose" in table:
        if "position_mm" in table or "look_at_mm" in table:
            bad(line, "[tracker] takes pose, or position_mm with look_at_mm, not both")
            return None
        return pose(table["pose"], "[tracker] pose", line)
    if not table:
        return None
    points = []
    for key in ("position_mm", "look_at_mm"):
        value = table.get(key)
        if not (isinstance(value, list) and len(value) == 3
                and all(isinstance(v, int | float) and not isinstance(v, bool)
                        and abs(v) <= 20_000 for v in value)):
            bad(line, f"[tracker] {key} must be three numbers in mm, got {value!r}")
            return None
        points.append(np.array(value, dtype=float) * 1e-3)
    if np.linalg.norm(points[1] - points[0]) < 1e-3:
        bad(line, "[tracker] look_at_mm must differ from position_mm")
        return None
    from ..laser.tracker import look_at

    return look_at(points[0], points[1])


def _registered_robot(name: str, bad, line: int) -> str | None:
    from ..registry import default_host

    known = default_host().names("robots")
    if name not in known:
        bad(line, f"[robot] name: unknown robot '{name}' (known: {', '.join(sorted(known))})")
        return None
    return name


def _robot_from_file(file: Path, bad, line: int) -> str | None:
    """The robot of a robot file (docs/robots.md), registered in this process' plugin host."""
    from ..errors import PluginError
    from .robots import register_robot_file

    try:
        robot = register_robot_file(file)
    except (InputError, PluginError) as exc:
        bad(line, f"[robot] file {file}: {exc.message}")
        return None
    return robot.name


def _obstacles(items: Any, path: Path, text: str, bad, pose) -> tuple[ObstacleSpec, ...]:
    if not isinstance(items, list):
        bad(_line_of(text, "obstacle"), "obstacles are [[obstacle]] tables")
        return ()
    if len(items) > MAX_OBSTACLES:
        bad(_line_of(text, "obstacle"), f"at most {MAX_OBSTACLES} obstacles, got {len(items)}")
        return ()
    out = []
    names: set[str] = set()
    for k, item in enumerate(items):
        line = _line_of(text, "obstacle", k)
        where = f"obstacle {k + 1}"
        if not isinstance(item, dict):
            bad(line, f"{where} must be a table")
            continue
        for key in sorted(set(item) - SECTION_KEYS["obstacle"]):
            bad(line, f"{where}: unknown key '{key}' "
                      f"(keys: {', '.join(sorted(SECTION_KEYS['obstacle']))})")
        name = str(item.get("name", f"obstacle-{k + 1}"))
        if name in names or name in ("part", "table"):
            bad(line, f"{where}: name '{name}' is taken")
        names.add(name)
        frame = item.get("frame", "cell")
        if frame not in FRAMES:
            bad(line, f"{where}: frame must be one of {', '.join(FRAMES)}, got {frame!r}")
            continue
        if "pose" not in item:
            bad(line, f"{where}: missing key 'pose'")
            continue
        T = pose(item["pose"], f"{where} pose", line)
        has_box, has_mesh = "box_mm" in item, "mesh" in item
        if has_box == has_mesh:
            bad(line, f"{where}: give box_mm = [x, y, z] or mesh = \"file.stl\", one of them")
            continue
        if T is None:
            continue
        if has_box:
            size = item["box_mm"]
            if not (isinstance(size, list) and len(size) == 3
                    and all(isinstance(v, int | float) and not isinstance(v, bool)
                            and 0 < v <= 20_000 for v in size)):
                bad(line, f"{where}: box_mm must be three edge lengths in (0, 20000] mm, "
                          f"got {size!r}")
                continue
            out.append(ObstacleSpec(name, frame, T, size=np.array(size, float) * 1e-3))
        else:
            mesh = _mesh(path.parent / str(item["mesh"]), str(item.get("unit", "mm")), where,
                         line, bad)
            if mesh is not None:
                out.append(ObstacleSpec(name, frame, T, vertices=mesh[0], faces=mesh[1]))
    return tuple(out)


def _mesh(file: Path, unit: str, where: str, line: int, bad
          ) -> tuple[np.ndarray, np.ndarray] | None:
    from ..parts.mesh import read_mesh

    if unit not in ("mm", "m"):
        bad(line, f"{where}: unit must be mm or m, got {unit!r}")
        return None
    try:
        mesh = read_mesh(file, unit)  # its triangles: no part's sections, normals or copy
    except InputError as exc:
        bad(line, f"{where}: mesh {file}: {exc.message}")
        return None
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=int)
