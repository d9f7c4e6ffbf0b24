"""Exporter `krl`: the plan as a KUKA KRL program (`.src` and its data list `.dat`) for a KUKA arm.

KRL as KUKA System Software 8 reads it (KUKA's "Operating and Programming Instructions for System
Integrators", KSS 8.x: program and data list structure, data types FRAME, E6POS, E6AXIS, motion
instructions PTP and LIN with approximation, system variables $TOOL, $BASE, $LOAD, $VEL, $ACC,
$APO; recalled, not at hand to quote):

    DEF name( ) ... END                    the program, in name.src
    DEFDAT name PUBLIC ... ENDDAT          its data list, in name.dat (same name)
    FRAME  {X, Y, Z, A, B, C}              mm; degrees, R = Rz(A) Ry(B) Rx(C)
    E6POS  {X, Y, Z, A, B, C, S, T, E1..E6}   S status, T turn (bits, below)
    E6AXIS {A1..A6, E1..E6}                degrees
    LIN P C_DIS / PTP J C_PTP              approximated (by $APO.CDIS mm, $APO.CPTP %)

A cell's linear track (docs/cells.md) is written as the E6POS's and E6AXIS's E1 (or the axis
its `external_axis` names), in mm, at the position the twin flew each viewpoint at. ASSUMED
controller set-up: the track is external axis E1, kinematically coupled with the robot (it
carries $ROBROOT; KUKA's KL linear units), $WORLD the robot root at E1 = 0, so $BASE stays where
the part is; LIN then moves E1 linearly with the TCP, as the twin's track follows the laser.

Frames. $BASE is the part frame in $ROBROOT (a floor-mounted robot, world = robot root);
$TOOL the laser frame in $FLANGE, which is tool0 of the twin's URDF (ROS-Industrial's
kuka_kr6_support says of its tool0, the same frame: "This frame corresponds to the $FLANGE
coordinate system in KUKA KRC controllers"). An E6POS is then the viewpoint itself: the laser
frame's pose in the part frame. $LOAD is the scanner mount's mass and centre of gravity.

Status S, from the joints the twin flew (twin.robot.opw's branch bits): bit 0 set when the wrist
centre is behind axis 1 (negative x in the A1 frame, KUKA's "overhead area"), bit 1 set when A3 is
at or beyond the angle where the forearm continues the lower arm (the wrist centre in front of
the lower arm), bit 2 set when A5 <= 0. Turn T: bit i set when axis i + 1 is negative.

Motion, as the twin flew it. Strokes: LIN through the viewpoints at the stroke's scan speed
($VEL.CP, m/s), approximated by the twin's scan zone radius ($APO.CDIS), exact stop at the
stroke's end, $ACC.CP the twin's path acceleration cap. A stroke of a lone viewpoint runs from
P<v>S through the viewpoint to P<v>E, lone_stroke long along the scanner's travel axis, as the
twin flies it. Transits: PTP to the joint values the twin chose at each viewpoint (E6AXIS, so
the configuration is the verified one), each an exact stop as in the twin, $VEL_AXIS the share
of each joint's speed limit the twin's transit reached (rounded up to a whole percent),
$VEL_EXTAX the track's share of its own (KSS: external axis PTP speed, %, recalled).

Home, approach and retract (twin.robot.motion, `home` in the settings): PTP JHOME, PTP
JAPPROACH (the approach point's joints) and PTP into the first stroke; after the last stroke PTP
JRETRACT and PTP JHOME, at the axis speeds the twin reached on those moves. The first PTP JHOME,
from wherever the robot stands, is not flown and goes at `approach_percent`.

Set-ups (`twin export --setups`, docs/placement.md "Set-ups"): one program, a local subprogram
SETUP<k>( ) per set-up after the main program's END in the same .src (KSS Expert Programming:
local subprograms share the module's data list; recalled), the main program calling them in
order. Each set-up sets its own $BASE (BPART<k>: the part where that set-up seats it) and has
its own points (PS<k>_0000, JS<k>_HOME, ...), flown as a single run's are. Without a turntable
the main program HALTs before each further set-up, a comment above the HALT naming the seat
pose: the operator re-fixtures the part and restarts (one program, one selection; each set-up
can still be run alone from its subprogram).

A turntable (a rotary axis carrying the part, docs/cells.md) is the external axis its
`external_axis` names (E2 with a track as E1), in degrees, 0 the cell file's angle 0 (the
E6POS and E6AXIS carry E1..E6, the external axes' positions, KSS 8 system integrators' manual).
ASSUMED controller set-up, stated in the header: the turntable is NOT kinematically coupled to
$BASE (no $BASE = EK(...) external kinematics): each set-up's $BASE is fixed, the part where
the turntable turned it, computed by the twin from the turntable's axis frame in the cell file.
Every point of a set-up carries its angle, so the turntable stands still while the robot scans;
it turns only in the PTP to the set-up's JS<k>_HOME (the robot's home axes, the set-up's angle),
at $VEL_EXTAX = 100 %, as the twin times the turns (its speed and acceleration limits).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from twin.components import Exporter
from twin.errors import InputError, PlanningError
from twin.fileio import atomic_write_text
from twin.geometry.quaternion import quaternion_to_matrix
from twin.hookspecs import hookimpl
from twin.model import Plan, ScannerMount
from twin.pipeline.setup_programs import (
    ProgramFlight,
    count_viewpoints,
    program_flights,
    turntable_home,
)
from twin.pipeline.simulate import problems
from twin.robot import opw
from twin.robot.axes import external_at, external_values
from twin.robot.cell import Cell, format_pose
from twin.robot.motion import (
    SCAN,
    MotionSettings,
    flown_viewpoints,
    stroke_vertices,
    via_viewpoints,
)
from twin.robot.urdf import rpy_angles

MM = 1e3
# KRL names: a letter or underscore, then letters, digits, _ or $; at most 24 characters.
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_$]{0,23}")
TOOL = "TSCANNER"
BASE = "BPART"


def _external(values: list[float | None]) -> str:
    """E1..E6 of an E6POS / E6AXIS: the cell's axes' values, 0.0 where it has none."""
    return ", ".join(f"E{i} {'0.0' if v is None else _num(v, 3)}"
                     for i, v in enumerate(values, start=1))



def _num(value: float, digits: int) -> str:
    text = f"{value:.{digits}f}"
    return "0.0" if float(text) == 0 else text


def _abc(R: np.ndarray) -> tuple[float, float, float]:
    """(3, 3) rotation -> KUKA's A, B, C, degrees: R = Rz(A) Ry(B) Rx(C)."""
    roll, pitch, yaw = rpy_angles(R)
    return math.degrees(yaw), math.degrees(pitch), math.degrees(roll)


def _frame(T: np.ndarray) -> str:
    """(4, 4) transform, m -> FRAME aggregate {X, Y, Z, A, B, C}, mm and degrees."""
    x, y, z = np.asarray(T)[:3, 3] * MM
    a, b, c = _abc(np.asarray(T)[:3, :3])
    return (f"{{X {_num(x, 3)}, Y {_num(y, 3)}, Z {_num(z, 3)}, A {_num(a, 4)}, "
            f"B {_num(b, 4)}, C {_num(c, 4)}}}")


def status_turn(robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q : (n, 6) rad, the robot's joints -> KUKA Status (n,) and Turn (n,) ints (module
    docstring)."""
    q = np.atleast_2d(q)
    cfx = opw.confdata(robot, q)[:, 3]
    behind_axis_1, behind_lower_arm = (cfx >> 2) & 1, (cfx >> 1) & 1
    status = behind_axis_1 + 2 * (1 - behind_lower_arm) + 4 * (q[:, 4] <= 0)
    turn = (q < 0).astype(int) @ (1 << np.arange(6))
    return status.astype(int), turn.astype(int)


@dataclass(frozen=True)
class KrlExporter(Exporter):
    """KUKA KRL program: name.src (motion) and name.dat (frames, E6POS, E6AXIS).

    module : the program's name (the .src/.dat stem is the output file's).
    approach_percent : axis speed, % of the limits, of the first PTP home (from where the
        robot stands; the twin flies from home).
    margin_tilt : fly (and write) strokes tilted about the laser line where that keeps their
        configuration (twin.robot.motion, module doc).
    trigger : the scanner's digital output, $OUT[trigger], switched on where a stroke starts
        and off where it ends (TRIGGER WHEN DISTANCE=0 / =1 on the stroke's first and last
        LIN: their start and end points, both exact stop points as the twin flies them); 0 for
        none.
    """

    name: ClassVar[str] = "krl"
    summary: ClassVar[str] = "KUKA KRL program (.src + .dat): LIN strokes, PTP transits"
    suffix: ClassVar[str] = ".src"
    needs_simulation: ClassVar[bool] = True
    # One program of a set-ups run (twin export --setups, a turntable cell): module doc.
    writes_setups: ClassVar[bool] = True
    module: str = "TwinScan"
    approach_percent: int = 10
    trigger: int = 0
    margin_tilt: bool = MotionSettings.margin_tilt

    def __post_init__(self) -> None:
        if not NAME.fullmatch(self.module):
            raise InputError(f"module '{self.module}' is not a KRL name (a letter, then letters, "
                             "digits or _, at most 24 characters)", stage="exporters",
                             component=self.name)
        # KSS digital outputs are $OUT[1] .. $OUT[4096].
        if not (isinstance(self.trigger, int) and 0 <= self.trigger <= 4096):
            raise InputError(f"trigger must be an output number in 1..4096, or 0 for none, got "
                             f"{self.trigger!r}", stage="exporters", component=self.name)
        if not (isinstance(self.approach_percent, int) and 1 <= self.approach_percent <= 100):
            raise InputError(f"approach_percent must be a whole number in 1..100, got "
                             f"{self.approach_percent!r}", stage="exporters", component=self.name)

    def motion_settings(self, base: MotionSettings | None = None) -> MotionSettings:
        """The settings the twin must time the trajectory with for this program."""
        return dataclasses.replace(base or MotionSettings(), margin_tilt=self.margin_tilt)

    def export(self, plan: Plan, out: Path, context: dict[str, Any]) -> Path:
        if "setups" in context:
            src, dat = self.setups_program(plan, context["setups"], context.get("turntable"))
        else:
            trajectory, report, cell = (context.get(k) for k in ("trajectory", "report", "cell"))
            if trajectory is None or report is None or cell is None:
                raise InputError("no simulation to take the joints and speeds from: simulate "
                                 "first (twin export runs it for this format)",
                                 stage="exporters", component=self.name)
            self._check_flown(cell, report)
            src, dat = self.program(plan, cell, trajectory)
        out = Path(out).with_suffix(".src")
        atomic_write_text(out.with_suffix(".dat"), dat)
        return atomic_write_text(out, src)

    def check_robot(self, robot) -> None:
        """Refuse another maker's robot (twin export asks before it searches set-ups)."""
        if robot.maker != "KUKA":
            raise InputError(f"KRL runs on KUKA controllers; the cell's robot is "
                             f"{robot.title or robot.name} (use --robot "
                             "kr6-r900-sixx or another KUKA arm)", stage="exporters",
                             component=self.name)

    def _check_flown(self, cell: Cell, report: dict[str, Any], setup: str = "") -> None:
        """Refuse another maker's robot, or a plan not flown cleanly."""
        self.check_robot(cell.robot)
        if not report["ok"]:
            raise PlanningError(f"not written: {setup}with the part at {report['part_pose']} "
                                f"the simulation finds "
                                f"{' and '.join(problems(report).values())}; run 'twin "
                                "simulate' for the diagnosis or move the part with --part-pose",
                                stage="export", component=self.name)

    def _check_mount(self, plan: Plan, cell: Cell) -> ScannerMount:
        mount = plan.scanner.mount
        if mount != cell.robot.mount:
            raise PlanningError("the twin flew another scanner mount than the plan's (laser "
                                "frame, housing or mass); simulate with the plan's scanner",
                                stage="export", component=self.name)
        return mount

    def _head(self, plan: Plan, viewpoints: int, cell: Cell) -> str:
        return (f"; Written by scan-path-twin from a {plan.scanner.name} plan of part "
                f"{plan.part.name}: {len(plan.scan_segments)} strokes, {viewpoints} viewpoints."
                + (f"\n; Track {cell.track.spec.name}: external axis {cell.track.spec.krl_name}"
                   " (mm), ASSUMED kinematically coupled ($ROBROOT rides on it)."
                   if cell.track is not None else ""))

    def program(self, plan: Plan, cell: Cell, trajectory) -> tuple[str, str]:
        """The .src and .dat texts. trajectory : twin.robot.motion.Trajectory the twin flew."""
        mount = self._check_mount(plan, cell)
        flight = _Flight(plan, cell, trajectory)
        header = (self._head(plan, len({v for seg in plan.path for v in seg.viewpoints}), cell)
                  + f"\n; Robot {cell.robot.name}; part frame ($BASE) in $ROBROOT: "
                    f"{_frame(cell.base_T_part)} (mm, degrees).")
        dat = ["&ACCESS RVP", "&REL 1", f"DEFDAT {self.module} PUBLIC", header,
               f"DECL FRAME {TOOL}={_frame(mount.flange_T_laser)}", *self._data(flight),
               "ENDDAT", ""]
        src = ["&ACCESS RVP", "&REL 1", f"DEF {self.module}( )", header,
               *self._settings(mount, trajectory, flight.frame), *self._moves(flight), "END", ""]
        return "\n".join(src), "\n".join(dat)

    def setups_program(self, plan: Plan, runs: list, turntable=None) -> tuple[str, str]:
        """The .src and .dat of a set-ups run (module doc, "Set-ups"): runs,
        twin.pipeline.setup_programs' SetupRun of each set-up; turntable : the AxisSpec they
        turn, or None."""
        flights = program_flights(_Flight, runs, turntable, self.name, "S{}_", BASE + "{}")
        for run in runs:
            self._check_flown(run.cell, run.report, f"set-up {run.number}: ")
            mount = self._check_mount(plan, run.cell)  # each the plan's
        first = flights[0]
        n = len(flights)
        viewpoints = count_viewpoints(flights)
        header = [self._head(plan, viewpoints, first.cell),
                  f"; Robot {first.cell.robot.name}; {n} set-ups, local subprograms "
                  f"SETUP1..SETUP{n}, each with its own $BASE ({BASE}1..{BASE}{n}: the part "
                  "frame where that set-up seats it, in $ROBROOT) and points; the main program "
                  "runs them in order."]
        if turntable is not None:
            header.append(f"; Turntable {turntable.name}: external axis {turntable.krl_name} "
                          "(deg, 0 = the cell file's angle 0), ASSUMED NOT kinematically "
                          "coupled (no $BASE = EK(..)): each $BASE is fixed, the part where "
                          "the turntable turned it, from its axis at "
                          f"{format_pose(turntable.cell_T_axis)} in the cell frame (calibrate "
                          "that frame on the cell). It turns only with the robot at home (PTP "
                          "to the set-up's JS<k>_HOME) and stands still while a set-up scans; "
                          "the twin checked every turn clear of the robot at home and of "
                          "the cell's bodies (at its margin).")
        else:
            header.append("; The part is re-fixtured by hand between set-ups: the program "
                          "HALTs before each further set-up, the seat pose to use in the "
                          "comment above the HALT; Start goes on.")
        header_text = "\n".join(header)
        dat = ["&ACCESS RVP", "&REL 1", f"DEFDAT {self.module} PUBLIC", header_text,
               f"DECL FRAME {TOOL}={_frame(mount.flange_T_laser)}"]
        for f in flights:
            dat += [f"DECL FRAME {f.frame}={_frame(f.cell.base_T_part)}", *self._data(f)]
        main = [*self._settings(mount, first.trajectory)]
        if turntable is not None:
            home, extax = turntable_home(runs, turntable, self.name)
            dat.append(f"DECL E6AXIS {JOINT_TARGETS['home']}="
                       f"{{{_axes(np.round(np.degrees(home), 4))}, {_external(extax)}}}")
            main += ["; the robot and the turntable home, from where they stand",
                     f"$VEL_EXTAX[{turntable.external_axis}] = {self.approach_percent}",
                     f"PTP {JOINT_TARGETS['home']}"]
        for run in runs:
            if turntable is not None:
                main.append(f"; set-up {run.number} of {n}: the turntable at "
                            f"{_num(run.turntable_deg, 3)} deg")
            else:
                main.append(f"; set-up {run.number} of {n}: the part's seat at "
                            f"{run.part_pose} (mm, deg, robot base frame)")
                if run.number > 1:
                    main += [f"; OPERATOR: re-fixture the part for set-up {run.number}, "
                             "then Start", "HALT"]
            main.append(f"SETUP{run.number}( )")
        if turntable is not None:
            main += ["; the turntable back home",
                     f"$VEL_EXTAX[{turntable.external_axis}] = 100",
                     f"PTP {JOINT_TARGETS['home']}"]
        dat += ["ENDDAT", ""]
        src = ["&ACCESS RVP", "&REL 1", f"DEF {self.module}( )", header_text, *main, "END"]
        for f, run in zip(flights, runs, strict=True):
            src += ["", f"DEF SETUP{run.number}( )",
                    f"; set-up {run.number}: the part's seat at {run.part_pose}",
                    f"$BASE = {f.frame}",
                    *([f"$VEL_EXTAX[{turntable.external_axis}] = 100"]
                      if turntable is not None else []),
                    *self._moves(f), "END"]
        src.append("")
        return "\n".join(src), "\n".join(dat)

    def _data(self, flight: _Flight) -> list[str]:
        """The data list's lines of a flight: its $BASE frame (a single run's), its joint
        targets and its points (E6AXIS and E6POS)."""
        cell = flight.cell
        dat = ([f"DECL FRAME {flight.frame}={_frame(cell.base_T_part)}"]
               if flight.frame == BASE else [])
        for key, state in flight.trajectory.targets.items():
            track = float(state[6]) if len(state) > 6 else None  # a track's position last
            dat.append(f"DECL E6AXIS {flight.joint(key)}="
                       f"{{{_axes(np.round(np.degrees(state[:6]), 4))}, "
                       f"{_external(external_at(cell, track, flight.turntable))}}}")
        for name, (position, quat, q, external) in self._points(flight).items():
            # Joints as written (4 decimals of a degree): a turn bit must agree with the sign of
            # the axis value the controller reads, also for a -1e-17 rad that prints as 0.0.
            q_deg = np.round(np.degrees(q), 4) + 0.0
            status, turn = status_turn(cell.robot, np.radians(q_deg)[None])
            a, b, c = _abc(quaternion_to_matrix(np.asarray(quat)))
            x, y, z = np.asarray(position) * MM
            dat.append(f"DECL E6AXIS J{name}={{{_axes(q_deg)}, {_external(external)}}}")
            dat.append(f"DECL E6POS P{name}={{X {_num(x, 3)}, Y {_num(y, 3)}, "
                       f"Z {_num(z, 3)}, A {_num(a, 4)}, B {_num(b, 4)}, C {_num(c, 4)}, "
                       f"S {status[0]}, T {turn[0]}, {_external(external)}}}")
        return dat

    def _points(self, flight: _Flight) -> dict[str, tuple]:
        """{name: (position (3,) m, quaternion wxyz, joints (6,) rad, external axis values)}:
        every viewpoint (its number) and the ends of the strokes of lone viewpoints (number +
        S / E), as flown."""
        plan, cell, trajectory = flight.plan, flight.cell, flight.trajectory
        q_vp = np.asarray(trajectory.viewpoint_q, dtype=float)
        positions, quats = flown_viewpoints(plan, trajectory)
        points: dict[str, tuple] = {}
        for i in sorted({v for seg in plan.path for v in seg.viewpoints}):
            points[flight.point(i)] = (positions[i], quats[i], q_vp[i],
                                       external_values(cell, trajectory, i, flight.turntable))
        for k, seg in enumerate(plan.path):
            if seg.kind != SCAN or len(seg.viewpoints) > 1:
                continue
            positions, quats, _ = stroke_vertices(plan, seg, trajectory.settings.lone_stroke)
            rows = np.flatnonzero((np.asarray(trajectory.segment) == k)
                                  & (np.asarray(trajectory.kind) == SCAN))
            for end, row in (("S", 0), ("E", -1)):
                at = rows[row] if len(rows) else None
                track = (None if at is None or trajectory.track is None
                         else float(trajectory.track[at]))
                points[flight.point(seg.viewpoints[0], end)] = (
                    positions[row], quats[row],
                    np.full(6, np.nan) if at is None else trajectory.q[at],
                    external_at(cell, track, flight.turntable))
        if not all(np.all(np.isfinite(q)) for _, _, q, _ in points.values()):
            raise PlanningError("a viewpoint has no joint solution in the simulation",
                                stage="export", component=self.name)
        return points

    def _settings(self, mount: ScannerMount, trajectory, base: str | None = None) -> list[str]:
        """The program's settings ($BASE = `base` where given: a set-up sets its own)."""
        settings = trajectory.settings
        cog = np.asarray(mount.cog) * MM
        return [
            f"$TOOL = {TOOL}", *([f"$BASE = {base}"] if base else []),
            f"$LOAD.M = {_num(mount.mass, 3)}",
            f"$LOAD.CM = {{X {_num(cog[0], 3)}, Y {_num(cog[1], 3)}, Z {_num(cog[2], 3)}, "
            "A 0.0, B 0.0, C 0.0}",
            "$LOAD.J = {X 0.0, Y 0.0, Z 0.0}",
            f"$ACC.CP = {_num(settings.scan_acceleration, 3)}",
            f"$APO.CDIS = {_num(_zone_mm(settings.scan_zone), 1)}",
            *(f"$VEL_AXIS[{j}] = {self.approach_percent}" for j in range(1, 7)),
            *(f"$ACC_AXIS[{j}] = 100" for j in range(1, 7))]

    def _moves(self, flight: _Flight) -> list[str]:
        plan, cell, trajectory = flight.plan, flight.cell, flight.trajectory
        moves: list[str] = []
        here = None
        stroke = 0
        homed = bool(trajectory.targets)
        if homed:
            moves += ["; home, from where the robot stands" if flight.turntable is None else
                      "; the turntable to the set-up's angle, the robot at home",
                      f"PTP {flight.joint('home')}",
                      *_transit(cell, trajectory, len(plan.path), "approach"),
                      f"PTP {flight.joint('approach')}"]
            here = "APPROACH"
        for index, seg in enumerate(plan.path):
            if seg.kind != SCAN:
                via = via_viewpoints(plan, index)
                if via:
                    moves += _transit(cell, trajectory, index, "transit")
                moves += [f"PTP J{flight.point(v)}" for v in via]
                here = flight.point(via[-1]) if via else here
                continue
            stroke += 1
            names = ([flight.point(v) for v in seg.viewpoints] if len(seg.viewpoints) > 1 else
                     [flight.point(seg.viewpoints[0], e) for e in ("S", "", "E")])
            moves.append(f"; stroke {stroke} of {len(plan.scan_segments)}")
            if here != names[0]:
                moves.append(f"PTP J{names[0]}")
            moves.append(f"$VEL.CP = {_num(seg.speed, 4)}")
            lins = [f"LIN P{name}" + ("" if k == len(names) - 1 else " C_DIS")
                    for k, name in enumerate(names[1:], start=1)]
            if self.trigger:
                on = f"TRIGGER WHEN DISTANCE=0 DELAY=0 DO $OUT[{self.trigger}]=TRUE"
                off = f"TRIGGER WHEN DISTANCE=1 DELAY=0 DO $OUT[{self.trigger}]=FALSE"
                lins = [on, *lins[:-1], off, lins[-1]] if len(lins) > 1 else [on, off, *lins]
            moves += lins
            here = names[-1]
        if homed:
            moves += [*_transit(cell, trajectory, len(plan.path) + 1, "retract and home"),
                      f"PTP {flight.joint('retract')}", f"PTP {flight.joint('home')}"]
        return moves


# The E6AXIS of the home, approach and retract moves (Trajectory.targets' keys).
JOINT_TARGETS = {"home": "JHOME", "approach": "JAPPROACH", "retract": "JRETRACT"}


@dataclass(frozen=True, eq=False)
class _Flight(ProgramFlight):
    """A flight the program writes (twin.pipeline.setup_programs.ProgramFlight): set-ups'
    prefixes "S1_".., `frame` the $BASE frame."""

    frame: str = BASE
    joint_names: ClassVar[dict[str, str]] = JOINT_TARGETS

    def point(self, viewpoint: int, end: str = "") -> str:
        """The name of a viewpoint's (or a lone stroke's end's) E6POS without its P / J."""
        return f"{self.prefix}{viewpoint:04d}{end}"




def _axes(q_deg: np.ndarray) -> str:
    return ", ".join(f"A{j + 1} {_num(q_deg[j], 4)}" for j in range(6))


def _transit(cell: Cell, trajectory, segment: int, what: str) -> list[str]:
    """The axis speed settings of a joint move: what the twin reached on `segment`."""
    percent = _transit_percent(cell.robot, trajectory, segment)
    lines = [f"; {what}, {percent} % of the axis speed limits",
             *(f"$VEL_AXIS[{j}] = {percent}" for j in range(1, 7))]
    if cell.track is not None:  # the track's PTP speed, % of its own limit
        lines.append(f"$VEL_EXTAX[{cell.track.spec.external_axis}] = "
                     f"{_transit_percent(cell.robot, trajectory, segment, cell.track)}")
    return lines


def _zone_mm(zone: str) -> float:
    """A RAPID-style zone name of the twin's settings ("fine", "z5") -> approximation radius,
    mm (the twin rounds its corners by that radius)."""
    return 0.0 if zone == "fine" else float(zone[1:])


def _transit_percent(robot, trajectory, segment: int, track=None) -> int:
    """The largest share of a joint's speed limit (of the `track`'s, given one) the twin
    reached on transit `segment`, whole percent rounded up (1..100)."""
    rows = np.flatnonzero(np.asarray(trajectory.segment) == segment)
    if len(rows) < 2:
        return 1
    q, limit = np.asarray(trajectory.q)[rows], robot.max_velocity
    if track is not None:
        q, limit = np.asarray(trajectory.track)[rows, None], np.array([track.spec.speed])
    speed = np.abs(np.diff(q, axis=0)) / np.diff(np.asarray(trajectory.t)[rows])[:, None]
    ratio = float(np.nanmax(speed / limit))
    return int(min(100, max(1, math.ceil(100.0 * ratio - 1e-9))))


@hookimpl
def twin_register_exporters(registry) -> None:
    registry.add(KrlExporter)
