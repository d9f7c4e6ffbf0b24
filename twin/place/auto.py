"""`--part-pose auto` and `twin place`: search the seat pose, write what was found.

DIR/place.json (`twin.place/1`): the pose to give as `--part-pose`, its figures (reach along
the strokes, joint-limit margin, and for the finalists flown in the twin: reachable share,
cycle time, collisions), the runners-up, and where nothing serves the plan, why.
DIR/reach_map.png: the share of viewpoints reachable with the seat anywhere on the floor, at
the best yaw and table height, the robot base and the chosen table drawn on it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, PlanningError
from ..fileio import atomic_write_json
from ..robot.cell import Cell, Seat, cell_for_plan, parse_pose, place_seat, surface_seat
from .search import FINALISTS, Placement, search, turned_strokes
from .setups import (
    AUTO,
    MAX_SETUPS,
    FreeSeats,
    SetupPlacement,
    Space,
    TurntableAngles,
    search_setups,
)

if TYPE_CHECKING:
    from ..model import Plan
    from ..parts.surface import Surface
    from ..progress import Progress
    from ..robot.cell_file import CellSpec
    from ..robot.robots import RobotModel

# Where a cell's own obstacles stand, the robot's front is no longer every direction: a finalist
# in their way is tried turned about axis 1 by these (the first flown cleanly is kept).
AZIMUTHS_DEG = (0.0, 45.0, -45.0, 90.0, -90.0, 135.0, -135.0)


@dataclass(frozen=True, eq=False)
class Placed:
    """The cell a command flies in and the plan as it is flown there: strokes the placement
    turned 180 deg about the fan bisector (`turned`, indices among the scan strokes) have
    their viewpoints' attitudes turned; positions, sections and path are the plan's."""

    cell: Cell
    plan: Plan
    turned: tuple[int, ...] = ()


def place_plan(plan: Plan, surface: Surface, robot_name: str, *, margin: float,
               turn: bool = True, spec: CellSpec | None = None, finalists: int = FINALISTS,
               progress: Progress | None = None) -> tuple[Placement, Placed]:
    """Search the seat pose for flying `plan` over `surface` with `robot_name`, each finalist
    flown in the twin with clearance `margin` (m); `turn`: strokes may be flown turned; `spec`:
    a cell file's obstacles (those fixed to the seat move with it; where others stand, each
    finalist is also tried turned about axis 1) and tracker. Returns the placement and what to
    fly."""
    robot, seat, fly = _flier(plan, surface, robot_name, margin, spec)
    placement = search(plan, robot, seat, fly=fly,
                       default=_default_pose(robot, plan.part.sweep_deg), turn=turn,
                       azimuths=_azimuths(spec), finalists=finalists,
                       progress=progress.step if progress is not None else None,
                       track=place_seat(robot, seat, np.eye(4), spec).track)
    best = placement.best
    return placement, Placed(place_seat(robot, seat, best.pose, spec),
                             turned_strokes(plan, best.turned), best.turned)


def _flier(plan: Plan, surface: Surface, robot_name: str, margin: float,
           spec: CellSpec | None) -> tuple[RobotModel, Seat, Callable[[Plan, np.ndarray], dict]]:
    """The robot carrying the plan's scanner, the part's seat, and the flight of a plan with
    the seat at a pose (the twin's report; a cell file's obstacles placed)."""
    from ..pipeline.simulate import simulate
    from ..robot.robots import get_robot

    robot = get_robot(robot_name, mount=plan.scanner.mount)
    seat = surface_seat(surface)

    fixed = fixed_spec(spec)

    def fly(flown: Plan, pose: np.ndarray) -> dict:
        return simulate(flown, surface, place_seat(robot, seat, pose, fixed),
                        margin=margin).report

    return robot, seat, fly


def _azimuths(spec: CellSpec | None) -> tuple[float, ...]:
    """The turns about axis 1 a flight may take where the cell has standing bodies."""
    standing = spec is not None and any(o.frame == "cell" for o in spec.obstacles)
    return AZIMUTHS_DEG if standing else (0.0,)


def place_setups(plan: Plan, surface: Surface, robot_name: str, *, margin: float,
                 count: int | None, turn: bool = True, spec: CellSpec | None = None,
                 progress: Progress | None = None) -> SetupPlacement:
    """The set-ups serving `plan` (twin.place.setups): the fewest (`count` None) or exactly
    `count`, each flown in the twin with clearance `margin` (m) among a cell file's bodies (a
    linear track's base moved under each pose; a turntable's angles whose turns collide
    avoided, the turns of those found in `turns`)."""
    robot, seat, fly = _flier(plan, surface, robot_name, margin, spec)

    def turns(placement: SetupPlacement) -> list:
        return placement_turns(placement, robot, surface, spec, margin)

    return search_setups(plan, robot, seat, setup_space(robot, seat, spec), fly=fly,
                         count=count, turn=turn, azimuths=_azimuths(spec),
                         progress=progress.step if progress is not None else None,
                         track=place_seat(robot, seat, np.eye(4), fixed_spec(spec)).track,
                         turns=turns if has_turntable(spec) else None)


def setup_space(robot: RobotModel, seat: Seat, spec: CellSpec | None) -> Space:
    """Where set-ups may put the part: the turntable's angles where the cell file has one (the
    part's seat at angle 0: its [part] pose, else centred on the turntable's axis, the axis
    frame's XY plane its top), else the seat anywhere in front of the robot."""
    turntable = spec.axis("part") if spec is not None else None
    if turntable is None:
        return FreeSeats(robot, seat)
    pose = spec.part_pose
    cell_T_seat = (turntable.cell_T_axis if pose is None or pose.strip().lower() == AUTO
                   else parse_pose(pose))
    return TurntableAngles(turntable, spec.in_base(cell_T_seat), spec.base_T_cell)


def fixed_spec(spec: CellSpec | None) -> CellSpec | None:
    """The cell file without its turntable, for a cell where the part stands at one angle
    (a set-up's seat pose says where the turntable turned it)."""
    if not has_turntable(spec):
        return spec
    return replace(spec, axes=tuple(a for a in spec.axes if a.carries != "part"))


def has_turntable(spec: CellSpec | None) -> bool:
    return spec is not None and spec.axis("part") is not None


def setup_flights(plan: Plan, surface: Surface, robot_name: str, spec: CellSpec | None,
                  margin: float, asked: int | Path | None, out: Path | None = None,
                  say: Callable[[str], None] | None = None) -> tuple[list, tuple]:
    """The set-ups to fly `plan` in: read from a place.json (`asked` a Path; checked against
    the plan and, on a turntable, each angle against its seat pose), or searched (`asked` a
    count, None for the fewest; place.json written into `out` where given, the search's summary
    given to `say`). Returns the twin.pipeline.setups.SetupFlights and the stretches no set-up
    serves (twin.place.setups.Piece)."""
    import json

    from ..fileio import read_input
    from ..pipeline.setups import SetupFlight
    from ..robot.robots import get_robot
    from .setups import setups_from_file
    from .setups import summary as search_summary

    robot = get_robot(robot_name, mount=plan.scanner.mount)
    seat = surface_seat(surface)
    unserved: tuple = ()
    if isinstance(asked, Path):
        source = str(asked)
        try:
            data = json.loads(read_input(asked, "set-ups file", "cli"))
        except ValueError as exc:
            raise InputError(f"{source} is not JSON: {exc}", stage="cli") from None
        chosen = setups_from_file(data, plan, source)
        turntable = has_turntable(spec)
        space = setup_space(robot, seat, spec)
        for k, (pose, _, about) in enumerate(chosen, 1):
            # A set-up's angle and its seat pose must agree: a program turns the turntable by
            # the angle and scans in the work object of the pose.
            if turntable != ("turntable_deg" in about):
                raise InputError(f"{source}: set-up {k} was searched "
                                 + ("without a turntable; this cell has one" if turntable else
                                    "on a turntable: give its --cell"), stage="cli")
            if turntable and not np.allclose(
                    space.poses(np.array([[float(about["turntable_deg"])]]))[0], pose,
                    atol=1e-6):
                raise InputError(f"{source}: set-up {k}'s part_pose is not where this cell's "
                                 f"turntable puts the part at {about['turntable_deg']} deg",
                                 stage="cli")
    else:
        from ..progress import progress

        with progress() as bar:
            found = place_setups(plan, surface, robot.name, margin=margin, count=asked,
                                 spec=spec, progress=bar)
        if out is not None:
            write_setups(found, robot.name, out)
        if say is not None:
            say(search_summary(found))
        chosen = [(s.pose, s.pieces, found.space.describe(s.row)) for s in found.setups]
        unserved = found.unserved
    if not chosen:  # nothing to fly: no set-up, turntable angle or seat pose serves a stretch
        raise PlanningError("no set-up serves any stroke of the plan: "
                            + "; ".join(p.label(plan) for p in unserved)
                            + " (twin place --setups says why; a turntable's travel, or the "
                            "cell, may be too small for the part)", stage="place")
    flights = [SetupFlight(place_seat(robot, seat, pose, fixed_spec(spec)), pieces, about)
               for pose, pieces, about in chosen]
    return flights, unserved


def parse_setups(text: str, *, file: bool = False) -> int | Path | None:
    """--setups: "auto" (None: the fewest), a count 1..MAX_SETUPS, or (with `file`) a
    place.json written by `twin place --setups`."""
    word = str(text).strip().lower()
    if word == AUTO:
        return None
    # a signed or fractional number is a wrong count, not a file's name ("-1" is no place.json)
    if re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)", word):
        if not word.isdigit() or not 1 <= int(word) <= MAX_SETUPS:
            raise InputError(f"--setups must be auto or a count in 1..{MAX_SETUPS}, got {text}",
                             stage="cli")
        return int(word)
    if file:
        return Path(text)
    raise InputError(f"--setups must be auto or a count in 1..{MAX_SETUPS}, got {text!r}",
                     stage="cli")


def write_setups(placement: SetupPlacement, robot_name: str, out: Path) -> Path:
    """DIR/place.json of a set-up search (a turntable's checked turns included)."""
    return atomic_write_json(out / "place.json", {**placement.to_dict(), "robot": robot_name})


def placement_turns(placement: SetupPlacement, robot: RobotModel, surface: Surface,
                    spec: CellSpec, margin: float) -> list:
    """The turntable's turns between the set-ups of `placement`, checked for collisions with
    the robot at its home joints (on a track, at the track's home; twin.pipeline.turns)."""
    from ..pipeline.turns import check_turns

    first = placement.setups[0]
    angles = [placement.space.describe(s.row)["turntable_deg"] for s in placement.setups]
    cell = place_seat(robot, surface_seat(surface), first.pose, fixed_spec(spec))
    home = None if cell.track is None else np.r_[cell.robot.home, cell.track.spec.home]
    return check_turns(surface, cell, angles[0], angles, spec, margin, home)


def _default_pose(robot, sweep_deg: float) -> np.ndarray | None:
    """The robot's default seat pose to compete among the finalists, if it has one."""
    from ..robot.cell import default_seat_pose

    try:
        return default_seat_pose(robot, sweep_deg)
    except InputError:
        return None


def write_placement(placement: Placement, cell: Cell, out: Path) -> list[Path]:
    """DIR/place.json and DIR/reach_map.png."""
    from ..evaluate.maps import TopView, draw_map

    m = placement.reach_map
    lo, hi = cell.table_size[:2] * -0.5, cell.table_size[:2] * 0.5
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]],
                        [lo[0], lo[1]]])
    table = corners @ cell.base_T_table[:2, :2].T + cell.base_T_table[:2, 3]
    base = 0.1 * np.column_stack([np.cos(np.linspace(0, 2 * math.pi, 49)),
                                  np.sin(np.linspace(0, 2 * math.pi, 49))])
    step = float(m.x[1] - m.x[0]) if len(m.x) > 1 else 0.025
    extent = [float(m.x[0] - step / 2) * 1e3, float(m.x[-1] + step / 2) * 1e3,
              float(m.y[0] - step / 2) * 1e3, float(m.y[-1] + step / 2) * 1e3]
    view = TopView(m.share.T, extent, "viridis", 0.0, 1.0, "share of viewpoints reachable",
                   f"reach map (robot base frame): the seat anywhere on the floor at yaw "
                   f"{m.yaw_deg:g} deg, table top z {m.z * 1e3:.0f} mm; chosen table outlined, "
                   f"robot base circled",
                   lines=(table * 1e3, base * 1e3),
                   crosses=cell.base_T_seat[None, :2, 3] * 1e3, crosses_label="chosen seat")
    written = [atomic_write_json(out / "place.json", {**placement.to_dict(),
                                                      "robot": cell.robot.name,
                                                      "cell": cell.frames()})]
    written.append(draw_map(view, out / "reach_map.png"))
    return written


def summary(placement: Placement) -> str:
    """What `twin place` and `--part-pose auto` print."""
    b = placement.best
    r = b.report or {}
    head = (f"placement: --part-pose={placement.to_dict()['part_pose']} "
            f"({placement.evaluated} seat poses searched); strokes {b.reach:.1%} reachable "
            f"in one IK branch, joint margin {b.joint_margin:.2f}"
            + (f", strokes {', '.join(map(str, b.turned))} flown with the scanner turned 180 deg"
               if b.turned else ""))
    if r:
        head += (f"; in the twin {r['reachable_fraction']:.1%} of viewpoints reachable and "
                 f"clear, cycle {r['cycle_time_s']:.2f} s")
    if placement.served:
        return head
    return head + "\nno placement serves the plan: " + "; ".join(placement.why_not)


def placed_from_option(robot_name: str | None, part_pose: str | None, plan: Plan,
                       surface: Surface, *, spec: CellSpec | None = None,
                       out: Path | None = None, margin: float | None = None,
                       verbose: bool = True) -> Placed:
    """What a command flies for its `--robot`, `--part-pose` (a seat pose in the robot base
    frame, None for the default, or "auto": searched, with place.json and reach_map.png written
    into `out`, and with `verbose` the summary printed) and `--cell` (`spec`: its robot, part
    pose, obstacles, tracker and margin, where the command's options do not say)."""
    from ..robot.robots import DEFAULT_ROBOT

    if spec is not None:
        check_scanner(spec, plan)
        if has_turntable(spec):  # before any search: its set-ups are flown by place/simulate
            raise InputError(f"cell file {spec.source} has a turntable: twin place, twin "
                             "simulate and twin export fly it in set-ups", stage="cell")
        robot_name = robot_name or spec.robot
        if part_pose is None and spec.part_pose is not None:
            part_pose = (AUTO if spec.part_pose.strip().lower() == AUTO
                         else spec.in_base(parse_pose(spec.part_pose)))
    robot_name = robot_name or DEFAULT_ROBOT
    if not (isinstance(part_pose, str) and part_pose.strip().lower() == AUTO):
        return Placed(cell_for_plan(robot_name, part_pose, surface, plan, spec), plan)
    from ..progress import progress

    with progress() as bar:
        placement, placed = place_plan(plan, surface, robot_name,
                                       margin=cell_margin_mm(spec) * 1e-3 if margin is None
                                       else margin,
                                       spec=spec, progress=bar)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_placement(placement, placed.cell, out)
    if verbose:
        print(summary(placement))
    return placed


def cell_margin_mm(spec: CellSpec | None) -> float:
    """The clearance every pair of bodies keeps, mm, where a command's --margin-mm does not
    say: the cell file's [check] margin_mm, else the twin's default (5 mm)."""
    from ..pipeline.simulate import DEFAULT_MARGIN

    return spec.margin_mm if spec is not None and spec.margin_mm is not None \
        else DEFAULT_MARGIN * 1e3


def check_scanner(spec: CellSpec, plan: Plan) -> None:
    """A cell file naming a scanner must name the plan's: the plan's viewpoints are for it."""
    if spec.scanner is not None and spec.scanner != plan.scanner.name:
        raise InputError(f"cell file {spec.source} has scanner {spec.scanner}, but the plan was "
                         f"made for {plan.scanner.name}; re-plan with --scanner {spec.scanner}",
                         stage="cell")
