"""Exporter `rapid`: the plan as an ABB RAPID module for the IRB1200 with the scanner.

RAPID data layouts used here (ABB RAPID reference manual, data types tooldata, wobjdata,
robtarget, confdata, speeddata, and instructions MoveL/MoveJ; read from the RobotWare 4/5
editions of the manual):

    tooldata  [robhold, tframe [[x, y, z], [q1..q4]], tload [mass, [cog], [aom q1..q4], ix, iy, iz]]
    wobjdata  [robhold, ufprog, ufmec, uframe [[x, y, z], [q]], oframe [[x, y, z], [q]]]
    robtarget [[x, y, z], [q1..q4], [cf1, cf4, cf6, cfx], [eax_a .. eax_f]]   (9E9: no axis)
    speeddata [v_tcp mm/s, v_ori deg/s, v_leax mm/s, v_reax deg/s]
    MoveL ToPoint, Speed, Zone, Tool \\WObj:=WObj;
    RelTool (Point, Dx, Dy, Dz)   a robtarget displaced in the tool frame, mm

Positions are mm, orientations quaternions [q1, q2, q3, q4] = [w, x, y, z]. The tool's TCP is
the laser frame in tool0 (the wrist frame), so a robtarget is the viewpoint itself, as flown (a
stroke the twin tilted for its configuration margin, `margin_tilt`, is written tilted): the laser
frame's pose in the work object, the part frame. The work object's user frame is the part pose in
the robot base frame (world = base: a floor-mounted robot with no base offset).

A cell's linear track (docs/cells.md) is written as the robtargets' external axis eax_a (or
the axis its `external_axis` names), in mm, at the position the twin flew each viewpoint at.
ASSUMED controller set-up: the track is that external axis of the robot's task, coordinated
with the robot (the track carries the robot's base frame, ABB's track motion), with the world
frame the base frame at track position 0, so the work object stays where the part is. MoveL
then moves the track linearly with the TCP between targets, as the twin's track follows the
laser; a lone viewpoint's 10 mm stroke keeps the track still (RelTool keeps the extax).

The module is written only for a plan the twin flew cleanly: `twin export` simulates first, and
a pose that is unreachable or collides refuses the export (a robot program that crashes is worse
than none).

One timing: the program's zone and speeds are the `MotionSettings` the twin timed the
trajectory with (`motion_settings()`; `twin export` simulates with them, and a trajectory timed
otherwise is refused). Fly-by `scan_zone` between viewpoints of a stroke, `fine` at its ends
(the twin blends those corners within the same zone and stops at the ends); vScanN the plan's
scan speeds; transits MoveJ at vTransit (`transit_speed`, the twin's laser frame speed cap),
every via point `fine` (the twin's transits stop there too). A stroke of a lone viewpoint runs
from RelTool(p, 0, -lone_stroke / 2, 0) to RelTool(p, 0, lone_stroke / 2, 0) through it, along
the scanner's travel axis, as the twin flies it.

Home, approach and retract, as the twin flew them (twin.robot.motion, `home` in the settings):
MoveAbsJ jHome, then MoveAbsJ jApproach (the approach point's joints) and MoveJ into the first
stroke; after the last stroke MoveAbsJ jRetract and MoveAbsJ jHome, all at vTransit, `fine`.
Joint targets, so that the controller goes to exactly the joints the twin went to; the first
MoveAbsJ jHome brings the robot home from wherever it stands (that move is not flown).

Configurations: every target of a stroke carries the confdata of the configuration the twin
started that stroke in (after its search of other IK branches for a colliding stroke), so the
MoveJ into a stroke (ConfJ \\On) puts the robot in the verified branch. Where the twin's joints
1, 4 or 6 cross a quadrant boundary along a stroke (its confdata would change, which ConfL \\On
stops at), the stroke runs with ConfL \\Off: the controller then keeps to the configuration
nearest the one it is in, continuously, as the twin flew it.

Set-ups (`twin export --setups`, docs/placement.md "Set-ups"): one module, a routine SetupK per
set-up and main calling them in order. Each set-up has its own work object wobjSK (the part
frame where that set-up seats the part) and its own targets (pSKV0000.., jSKHome..), flown as a
single run's are. Without a turntable, main stops between set-ups with the pose to re-fixture
the part at on the FlexPendant (TPWrite, then Stop: the operator re-fixtures and restarts): one
program, one cycle, guided, where each set-up can still be run alone from its routine, which an
ABB programmer expects more than N modules to load in turn. ABB RAPID reference: TPWrite
writes a string of at most 80 characters on the FlexPendant; Stop stops the program, and
start goes on with the next instruction.

A turntable (a rotary axis carrying the part, docs/cells.md) is the logical external axis its
`external_axis` names (eax_b with a track as eax_a), in degrees from its calibration position,
which is the cell file's angle 0 (RAPID reference, extjoint: "for rotating axes, the position is
defined as the rotation in degrees from the calibration position"). ASSUMED controller set-up,
stated in the header: the turntable is a mechanical unit of the robot's task, not coordinated
with it (ufprog TRUE, ufmec ""): each set-up's work object is fixed, the part where the
turntable turned it, computed by the twin from the turntable's axis frame in the cell file.
Every target of a set-up carries its angle, so the turntable stands still while the robot
scans; it turns only in the MoveAbsJ to the set-up's home (jSKHome: the robot's home joints, the
set-up's angle), at vTurn, whose v_reax is the turntable's speed (speeddata: "v_reax: the
velocity of rotating external axes, deg/s"). main starts at jHome (the robot and the turntable
home) and ends there, as the twin times the turns.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from twin.components import Exporter
from twin.errors import InputError, PlanningError
from twin.fileio import atomic_write_text
from twin.geometry.quaternion import matrix_to_quaternion
from twin.hookspecs import hookimpl
from twin.model import Plan, ScannerMount, Segment
from twin.pipeline.setup_programs import (
    ProgramFlight,
    count_viewpoints,
    program_flights,
    turntable_home,
)
from twin.pipeline.simulate import problems
from twin.robot import opw
from twin.robot.axes import external_at, external_values
from twin.robot.cell import Cell, default_cell, format_pose
from twin.robot.motion import (
    SCAN,
    MotionSettings,
    Trajectory,
    flown_viewpoints,
    via_viewpoints,
)

MM = 1e3
# RAPID identifiers: a letter, then letters, digits or underscores, 32 characters at most
# (ABB RAPID reference manual, basic elements: identifiers).
RAPID_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")
MODULE = "TwinScan"
TOOL = "tScanner"
WOBJ = "wobjPart"


def _num(value: float, digits: int) -> str:
    text = f"{value:.{digits}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _vec(values: np.ndarray, digits: int) -> str:
    return "[" + ", ".join(_num(v, digits) for v in values) + "]"


def _pose(T: np.ndarray) -> str:
    """(4, 4) transform in metres -> RAPID pose [[x, y, z], [q1, q2, q3, q4]] in mm."""
    return f"[{_vec(T[:3, 3] * MM, 3)}, {_vec(matrix_to_quaternion(T[:3, :3]), 9)}]"


def _extax(values: list[float | None]) -> str:
    """robtarget extax: the axes' values, 9E9 where the cell has no such axis."""
    return "[" + ", ".join("9E9" if v is None else _num(v, 3) for v in values) + "]"


# The joint targets of the home, approach and retract moves (Trajectory.targets' keys).
JOINT_TARGETS = {"home": "jHome", "approach": "jApproach", "retract": "jRetract"}


@dataclass(frozen=True, eq=False)
class _Flight(ProgramFlight):
    """A flight the module writes (twin.pipeline.setup_programs.ProgramFlight): set-ups'
    prefixes "S1".., `frame` the work object."""

    frame: str = WOBJ
    joint_names: ClassVar[dict[str, str]] = JOINT_TARGETS

    def target(self, viewpoint: int) -> str:
        return f"p{self.prefix}V{viewpoint:04d}"

    def move(self, kind: str, target: str, speed: str, zone: str) -> str:
        return f"{kind} {target}, {speed}, {zone}, {TOOL} \\WObj:={self.frame};"


@dataclass(frozen=True)
class RapidExporter(Exporter):
    """ABB RAPID module: tooldata, wobjdata, a robtarget per viewpoint, MoveL/MoveJ.

    scan_zone : RAPID predefined zonedata of a stroke's via viewpoints (twin.robot.motion.ZONES).
    transit_speed : TCP speed of MoveJ transits, m/s, at most v7000's.
    margin_tilt : fly (and write) strokes tilted about the laser line where that keeps their
        configuration (twin.robot.motion, module doc).
    These are MotionSettings fields, with its defaults: the program says what the twin timed.
    module, procedure : the names of the module and of its procedure (RAPID identifiers).
    trigger : a digital output switched on at each stroke's start and off at its end (SetDO,
        at the stroke's stop points, where the twin stops too); "" for none.
    """

    name: ClassVar[str] = "rapid"
    summary: ClassVar[str] = "ABB RAPID module (.mod): MoveL strokes at scan speed, MoveJ transits"
    suffix: ClassVar[str] = ".mod"
    needs_simulation: ClassVar[bool] = True
    # One program of a set-ups run (twin export --setups, a turntable cell): module doc.
    writes_setups: ClassVar[bool] = True
    scan_zone: str = MotionSettings.scan_zone
    transit_speed: float = MotionSettings.transit_speed
    margin_tilt: bool = MotionSettings.margin_tilt
    module: str = MODULE
    procedure: str = "main"
    trigger: str = ""

    def __post_init__(self) -> None:
        try:
            self.motion_settings()
        except InputError as exc:
            raise InputError(exc.message, stage="exporters", component=self.name) from None
        for key in ("module", "procedure", "trigger"):
            value = getattr(self, key)
            if (value or key != "trigger") and not RAPID_IDENTIFIER.fullmatch(str(value)):
                raise InputError(f"{key} {value!r} is not a RAPID name (a letter, then up to 31 "
                                 "letters, digits or _)", stage="exporters", component=self.name)

    def motion_settings(self, base: MotionSettings | None = None) -> MotionSettings:
        """The settings the twin must time the trajectory with for this program."""
        return dataclasses.replace(base or MotionSettings(), scan_zone=self.scan_zone,
                                   transit_speed=self.transit_speed,
                                   margin_tilt=self.margin_tilt)

    def export(self, plan: Plan, out: Path, context: dict[str, Any]) -> Path:
        if "setups" in context:
            return atomic_write_text(out, self.setups_text(plan, context["setups"],
                                                           context.get("turntable")))
        trajectory, report = context.get("trajectory"), context.get("report")
        if trajectory is None or report is None:
            raise InputError("no simulation to take the configurations from: simulate first "
                             "(twin export runs it for this format)", stage="exporters",
                             component=self.name)
        self._check_flown(trajectory, report)
        cell = context.get("cell") or default_cell()
        return atomic_write_text(out, self.module_text(plan, cell, trajectory))

    def _check_flown(self, trajectory: Trajectory, report: dict[str, Any],
                     setup: str = "") -> None:
        """Refuse a trajectory timed otherwise than this program says, or not flown cleanly."""
        timed = trajectory.settings
        if timed != self.motion_settings(timed):
            raise InputError(f"the twin timed the trajectory with zone {timed.scan_zone} and "
                             f"transits at {timed.transit_speed * MM:g} mm/s, this program would "
                             f"say {self.scan_zone} and {self.transit_speed * MM:g} mm/s: "
                             "simulate with the exporter's motion_settings() (twin export does)",
                             stage="exporters", component=self.name)
        if not report["ok"]:
            raise PlanningError(f"not written: {setup}with the part at {report['part_pose']} "
                                f"the simulation finds "
                                f"{' and '.join(problems(report).values())}; run 'twin "
                                "simulate' for the diagnosis or move the part with --part-pose",
                                stage="export", component=self.name)

    def _configurations(self, flight: _Flight) -> tuple[dict[int, np.ndarray], set[int]]:
        """confdata of every viewpoint (its stroke's start as flown) and the plan.path indices
        of the strokes whose quadrants change along the way."""
        plan, cell, trajectory = flight.plan, flight.cell, flight.trajectory
        # A viewpoint only a transit passes keeps its own; a stroke's take the stroke's start.
        q = trajectory.viewpoint_q
        known = np.flatnonzero(np.isfinite(q).all(axis=1))
        conf = dict(zip(known.tolist(), opw.confdata(cell.robot, q[known]), strict=True))
        free: set[int] = set()
        for k, seg in enumerate(plan.path):
            if seg.kind != SCAN:
                continue
            q = trajectory.q[(trajectory.segment == k) & (trajectory.kind == SCAN)]
            if len(q) == 0 or not np.all(np.isfinite(q)):
                raise PlanningError(f"stroke {k} has no joint solution along the simulation",
                                    stage="export", component=self.name)
            flown = opw.confdata(cell.robot, q)
            if np.ptp(flown[:, :3], axis=0).any():
                free.add(k)
            conf.update({v: flown[0] for v in seg.viewpoints})
        return conf, free

    def module_text(self, plan: Plan, cell: Cell, trajectory: Trajectory) -> str:
        """The whole module as text, for the trajectory the simulation flew."""
        flight = _Flight(plan, cell, trajectory)
        order = sorted({v for seg in plan.path for v in seg.viewpoints})
        speeds = _speeds([flight])
        lines = [*self._head(plan, len(order)),
                 f"  ! Robot {cell.robot.name}; part frame at {format_pose(cell.base_T_part)} "
                 "(x,y,z mm, roll,pitch,yaw deg extrinsic XYZ) in the robot base frame.",
                 *self._units(cell, trajectory.settings),
                 *self._tool_speeds(plan, [flight], speeds),
                 *self._data(flight),
                 "", f"  PROC {self.procedure}()", "    ConfJ \\On;", "    ConfL \\On;",
                 *self._routine(flight, "vTransit", speeds), "  ENDPROC",
                 "ENDMODULE", ""]
        return "\n".join(lines)

    def setups_text(self, plan: Plan, runs: list, turntable=None) -> str:
        """The module of a set-ups run (module doc): runs, twin.pipeline.setup_programs'
        SetupRun of each set-up; turntable : the AxisSpec they turn, or None."""
        flights = program_flights(_Flight, runs, turntable, self.name, "S{}", "wobjS{}")
        for run in runs:
            self._check_flown(run.trajectory, run.report, f"set-up {run.number}: ")
        first = flights[0]
        n = len(flights)
        viewpoints = count_viewpoints(flights)
        lines = [*self._head(plan, viewpoints),
                 f"  ! Robot {first.cell.robot.name}; {n} set-ups, routines Setup1..Setup{n}, "
                 "each with its own work object "
                 f"wobjS1..wobjS{n} (the part frame where that set-up seats the part) and "
                 "targets; main runs them in order.",
                 *self._units(first.cell, first.trajectory.settings)]
        if turntable is not None:
            lines += [f"  ! Turntable {turntable.name}: external axis {turntable.rapid_name} (deg "
                      "from its calibration position = the cell file's angle 0), ASSUMED a",
                      "  ! mechanical unit of this task NOT coordinated with the robot: each "
                      "work object is fixed, the part where the turntable turned it, from its "
                      f"axis at {format_pose(turntable.cell_T_axis)} in the cell frame",
                      "  ! (calibrate that frame on the cell). It turns only with the robot "
                      "at home (MoveAbsJ jSKHome at vTurn) and stands still while a set-up "
                      "scans; the twin checked every turn clear of the robot at home and of "
                      "the cell's bodies (at its margin)."]
        else:
            lines.append("  ! The part is re-fixtured by hand between set-ups: main stops "
                         "(TPWrite, Stop) with the seat pose to use; Start goes on.")
        speeds = _speeds(flights)
        lines += self._tool_speeds(plan, flights, speeds)
        if turntable is not None:
            transit = _num(first.trajectory.settings.transit_speed * MM, 3)
            lines.append(f"  CONST speeddata vTurn := [{transit}, 500, 5000, "
                         f"{_num(float(turntable.to_unit(turntable.speed)), 3)}];")
        for f in flights:
            lines += [f"  PERS wobjdata {f.frame} := [FALSE, TRUE, \"\", "
                      f"{_pose(f.cell.base_T_part)}, [[0, 0, 0], [1, 0, 0, 0]]];",
                      *self._data(f)]
        if turntable is not None:
            home, extax = turntable_home(runs, turntable, self.name)
            lines.append(f"  CONST jointtarget {JOINT_TARGETS['home']} := "
                         f"[{_vec(np.degrees(home), 6)}, {_extax(extax)}];")
        main = ["ConfJ \\On;", "ConfL \\On;"]
        if turntable is not None:
            main += ["! the robot and the turntable home, from where they stand",
                     first.move("MoveAbsJ", JOINT_TARGETS["home"], "vTurn", "fine")]
        for run in runs:
            if turntable is not None:
                main.append(f"! set-up {run.number} of {n}: the turntable at "
                            f"{_num(run.turntable_deg, 3)} deg")
            else:
                main.append(f"! set-up {run.number} of {n}: the part's seat at {run.part_pose}")
                if run.number > 1:
                    main += [f'TPWrite "Set-up {run.number} of {n}: re-fixture the part, '
                             'seat at";', f'TPWrite "{run.part_pose} (mm, deg), then Start";',
                             "Stop;"]
            main.append(f"Setup{run.number};")
        if turntable is not None:
            main += ["! the turntable back home",
                     first.move("MoveAbsJ", JOINT_TARGETS["home"], "vTurn", "fine")]
        lines += ["", f"  PROC {self.procedure}()", *(f"    {m}" for m in main), "  ENDPROC"]
        for f, run in zip(flights, runs, strict=True):
            lines += ["", f"  PROC Setup{run.number}()",
                      f"    ! part's seat at {run.part_pose} in the robot base frame",
                      *self._routine(f, "vTransit" if turntable is None else "vTurn",
                                     speeds),
                      "  ENDPROC"]
        lines += ["ENDMODULE", ""]
        return "\n".join(lines)

    def _head(self, plan: Plan, viewpoints: int) -> list[str]:
        return [f"MODULE {self.module}",
                f"  ! Written by scan-path-twin from a {plan.scanner.name} plan of part "
                f"{plan.part.name}: {len(plan.scan_segments)} strokes, "
                f"{viewpoints} viewpoints."]

    def _units(self, cell: Cell, settings: MotionSettings) -> list[str]:
        return ["  ! Units mm and degrees; orient = [q1, q2, q3, q4] = [w, x, y, z].",
                *([f"  ! Track {cell.track.spec.name}: external axis "
                   f"{cell.track.spec.rapid_name} (mm), ASSUMED coordinated with the robot, "
                   "world = base frame at 0."] if cell.track is not None else []),
                f"  ! Timed in the twin as programmed: strokes {settings.scan_zone}, transits "
                f"{_num(settings.transit_speed * MM, 3)} mm/s, stop points at stroke ends."]

    def _tool_speeds(self, plan: Plan, flights: list[_Flight], speeds: list[float]
                     ) -> list[str]:
        """The tooldata (the single run's work object too) and the speeddata of the stroke
        `speeds` (_speeds)."""
        first = flights[0]
        tools = {self._tooldata(f.cell, plan.scanner.mount) for f in flights}
        if len(tools) > 1:
            raise PlanningError("the set-ups were flown with different scanner mounts",
                                stage="export", component=self.name)
        lines = [f"  PERS tooldata {TOOL} := {tools.pop()};"]
        if first.frame == WOBJ:
            lines.append(f"  PERS wobjdata {WOBJ} := [FALSE, TRUE, \"\", "
                         f"{_pose(first.cell.base_T_part)}, [[0, 0, 0], [1, 0, 0, 0]]];")
        lines += [f"  CONST speeddata {_speed_name(speeds, s)} := [{_num(s * MM, 3)}, 500, "
                  "5000, 1000];" for s in speeds]
        lines.append(f"  CONST speeddata vTransit := "
                     f"[{_num(first.trajectory.settings.transit_speed * MM, 3)}, 500, 5000, "
                     "1000];")
        return lines

    def _data(self, flight: _Flight) -> list[str]:
        """The robtargets of a flight's viewpoints as flown, and its joint targets."""
        plan, cell, trajectory = flight.plan, flight.cell, flight.trajectory
        order = sorted({v for seg in plan.path for v in seg.viewpoints})
        conf, _ = self._configurations(flight)
        # The viewpoints as flown: the plan's, tilted where the twin tilted their stroke.
        positions, quats = flown_viewpoints(plan, trajectory)
        lines = []
        for i in order:
            quat = quats[i] * (1.0 if quats[i][0] >= 0 else -1.0)
            extax = external_values(cell, trajectory, i, flight.turntable)
            lines.append(f"  CONST robtarget {flight.target(i)} := "
                         f"[{_vec(positions[i] * MM, 3)}, "
                         f"{_vec(quat / np.linalg.norm(quat), 9)}, {_vec(conf[i], 0)}, "
                         f"{_extax(extax)}];")
        for key in JOINT_TARGETS:
            if key in trajectory.targets:
                state = trajectory.targets[key]  # with a track (7,): its position last
                track = float(state[6]) if len(state) > 6 else None
                lines.append(f"  CONST jointtarget {flight.joint(key)} := "
                             f"[{_vec(np.degrees(state[:6]), 6)}, "
                             f"{_extax(external_at(cell, track, flight.turntable))}];")
        return lines

    def _routine(self, flight: _Flight, home_speed: str, speeds: list[float]) -> list[str]:
        """The instructions of a flight's routine, indented (main's for a single run);
        `home_speed`: of the first move home (at vTurn where it turns a turntable); `speeds`:
        the module's stroke speeds (its vScanN)."""
        moves = self._moves(flight, {s: _speed_name(speeds, s) for s in speeds})
        if flight.trajectory.targets:
            first = ("! from where the robot stands to home" if flight.turntable is None else
                     f"! the turntable to {_num(flight.angle_deg, 3)} deg, the robot at home")
            moves = [f"{first}, and to the approach point",
                     flight.move("MoveAbsJ", flight.joint("home"), home_speed, "fine"),
                     flight.move("MoveAbsJ", flight.joint("approach"), "vTransit", "fine"),
                     *moves, "! retract and home",
                     flight.move("MoveAbsJ", flight.joint("retract"), "vTransit", "fine"),
                     flight.move("MoveAbsJ", flight.joint("home"), "vTransit", "fine")]
        return [f"    {m}" for m in moves]

    def _tooldata(self, cell: Cell, mount: ScannerMount) -> str:
        # The plan's scanner mount: TCP the laser frame, load its mass at its centre of gravity
        # as a spot load. The twin must have flown that same TCP.
        if not np.allclose(mount.flange_T_laser, cell.robot.flange_T_laser, rtol=0, atol=1e-9):
            raise PlanningError("the twin flew another scanner mount than the plan's (its laser "
                                "frame in tool0 differs); simulate with the plan's scanner",
                                stage="export", component=self.name)
        return (f"[TRUE, {_pose(mount.flange_T_laser)}, [{_num(mount.mass, 3)}, "
                f"{_vec(np.asarray(mount.cog) * MM, 3)}, [1, 0, 0, 0], 0, 0, 0]]")

    @staticmethod
    def _stroke_targets(flight: _Flight, seg: Segment, lone_stroke: float) -> list[str]:
        """The targets a stroke passes, as RAPID expressions (module doc)."""
        if len(seg.viewpoints) > 1:
            return [flight.target(v) for v in seg.viewpoints]
        name, half = flight.target(seg.viewpoints[0]), _num(0.5 * lone_stroke * MM, 3)
        return [f"RelTool({name}, 0, -{half}, 0)", name, f"RelTool({name}, 0, {half}, 0)"]

    def _moves(self, flight: _Flight, speed_name: dict[float, str]) -> list[str]:
        """The instructions of a flight, the twin's pieces in its order (module doc)."""
        plan, settings = flight.plan, flight.trajectory.settings
        _, free = self._configurations(flight)
        moves: list[str] = []
        here = None
        stroke = 0
        for k, seg in enumerate(plan.path):
            if seg.kind != SCAN:
                via = via_viewpoints(plan, k)
                if via:
                    moves.append("! transit through viewpoints")
                for v in via:
                    here = flight.target(v)
                    moves.append(flight.move("MoveJ", here, "vTransit", "fine"))
                continue
            stroke += 1
            targets = self._stroke_targets(flight, seg, settings.lone_stroke)
            moves.append(f"! stroke {stroke} of {len(plan.scan_segments)}")
            if here != targets[0]:
                moves.append(flight.move("MoveJ", targets[0], "vTransit", "fine"))
            if k in free:
                moves += ["! joint 1, 4 or 6 changes quadrant along this stroke", "ConfL \\Off;"]
            if self.trigger:
                moves.append(f"SetDO {self.trigger}, 1;")
            for i, target in enumerate(targets[1:], start=2):
                zone = "fine" if i == len(targets) else settings.scan_zone
                moves.append(flight.move("MoveL", target, speed_name[seg.speed], zone))
            if self.trigger:
                moves.append(f"SetDO {self.trigger}, 0;")
            if k in free:
                moves.append("ConfL \\On;")
            here = targets[-1]
        return moves


def _speeds(flights: list[_Flight]) -> list[float]:
    """The stroke speeds of the flights, sorted: vScan1, vScan2, ..."""
    return sorted({seg.speed for f in flights for seg in f.plan.scan_segments})


def _speed_name(speeds: list[float], speed: float) -> str:
    """vScanN of a stroke speed among the module's sorted `speeds`."""
    return f"vScan{speeds.index(speed) + 1}"


@hookimpl
def twin_register_exporters(registry) -> None:
    registry.add(RapidExporter)

