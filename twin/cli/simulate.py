"""`twin simulate`: fly a plan in the robot twin; write DIR/report.json and DIR/trajectory.csv."""

from __future__ import annotations

import argparse
import contextlib
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..evaluate.gates import check_gate_limits, failed, gates
from ..laser.options import add_arguments as add_laser_arguments
from ..place import MAX_SETUPS
from .options import (
    add_cell_options,
    add_limit_options,
    apply_limit_options,
    check_dt_ms,
    check_out_dir,
    check_trajectory_size,
    margin_mm_of,
    robot_of,
)
from .output import add_output_options, paths

if TYPE_CHECKING:
    from ..parallel import Ahead

# Every file a run may write into DIR: an earlier run's go together (twin.fileio.StagedFolder).
OUTPUTS = ("report.json", "trajectory.csv", "timings.json", "cloud.ply", "coverage.png",
           "deviation.png", "place.json", "reach_map.png", "view.html",
           *(f"setup-{k}" for k in range(1, MAX_SETUPS + 1)))
# report.json's figures the --json summary repeats (those present: the laser's only with it).
SUMMARY_KEYS = ("ok", "passed", "robot", "part", "part_pose", "n_viewpoints",
                "reachable_fraction", "sample_reachable_fraction", "cycle_time_s",
                "scan_time_s", "transit_time_s", "max_joint_speed_ratio",
                "scan_samples_over_acceleration", "unplanned_transits", "turned_strokes",
                "points_captured", "coverage_fraction", "uncovered_regions_total",
                "max_deviation_mm", "std_deviation_mm")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate", help="check a plan on the robot: reach, collisions, cycle time",
        description="Fly PLAN (a plan.json) in the PyBullet twin of the robot cell and write "
                    "DIR/report.json, DIR/trajectory.csv and DIR/timings.json. Exit 0: every "
                    "pose reachable and clear and the quality gates met; 1: written, but "
                    "something is unreachable or collides, or the coverage or deviation "
                    "misses its gate (see the report); 2: bad input. --part-pose auto "
                    "searches the placement first (twin place). A pose starting with a minus "
                    "sign is given as --part-pose=-100,0,0,0,0,0.")
    p.add_argument("plan", metavar="PLAN", help="plan.json written by 'twin plan'")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder")
    add_cell_options(p)
    add_limit_options(p)
    p.add_argument("--margin-mm", type=float, default=None,
                   help="clearance every pair of bodies must keep, mm (default: the --cell "
                        "file's, else 5)")
    p.add_argument("--dt-ms", type=float, default=4.0,
                   help="trajectory sampling step, ms, 0.5..100 (default 4)")
    p.add_argument("--min-coverage", metavar="PERCENT", type=float, default=99.0,
                   help="exit 1 when the laser covers less of the scanned faces (default 99)")
    p.add_argument("--max-deviation-mm", metavar="MM", type=float, default=None,
                   help="exit 1 when the deviation at the CMM lines exceeds this (default: no "
                        "gate)")
    p.add_argument("--setups", metavar="N|auto|PLACE.json", default=None,
                   help="scan the part in set-ups, each from its own seat pose, and merge the "
                        "clouds in the part frame: 'auto' the fewest that serve every stroke, N "
                        "exactly N (searched as twin place --setups does, place.json written), "
                        "or the place.json of 'twin place --setups' (flown as it says). Each "
                        "set-up's run goes to DIR/setup-K/; the report gives the coverage of "
                        "the union, of each set-up and their overlap")
    p.add_argument("--gui", action="store_true",
                   help="open PyBullet's window: the path drawn, the robot moving in real time")
    p.add_argument("--no-view", action="store_true",
                   help="do not write DIR/view.html (the part, path, robot poses and problems "
                        "in 3D, offline; ~5 MB)")
    add_laser_arguments(p)
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..fileio import StagedFolder
    from ..laser.options import options_from_args
    from ..parallel import command_workers, spread_over
    from ..pipeline.simulate import plan_surface
    from ..place.auto import has_turntable
    from ..planfile import read_plan

    margin_mm = margin_mm_of(args)
    dt = check_dt_ms(args.dt_ms)
    check_gate_limits(args.min_coverage / 100.0, args.max_deviation_mm)
    workers = command_workers()
    out = check_out_dir(args.out)
    apply_limit_options(args)
    laser = options_from_args(args)
    if args.gui:
        from ..sim.world import require_display

        require_display()
    start = time.perf_counter()
    plan = read_plan(args.plan)
    check_trajectory_size(plan, dt, "use a larger --dt-ms or faster strokes")
    setups = args.setups is not None or has_turntable(args.cell)
    painter = None
    if laser is not None and not setups:
        from ..laser.integrate import map_painter

        # Forked before the part is loaded: the child's imports (matplotlib) run on the other
        # core while this process imports and builds the part and the robot twin.
        with spread_over(workers):
            painter = map_painter(laser)
    with painter or contextlib.nullcontext():
        surface = plan_surface(plan)
        staged = StagedFolder(out, OUTPUTS)  # swapped in whole once written: one run per folder
        if setups:
            return _run_setups(args, plan, surface, staged, laser, margin_mm * 1e-3, dt, start,
                               workers)
        return _fly(args, plan, surface, staged, laser, margin_mm, dt, start, workers, painter)


def _fly(args: argparse.Namespace, plan, surface, staged, laser, margin_mm: float, dt: float,
         start: float, workers: int, painter: Ahead | None) -> int:
    """`twin simulate` of one placement: the robot twin, the laser (its maps by `painter`, a
    child forked earlier, or None), the files."""
    from ..fileio import atomic_write_json, atomic_write_text
    from ..parallel import spread_over
    from ..pipeline.simulate import simulate
    from ..place.auto import placed_from_option
    from ..progress import progress
    from ..robot.motion import trajectory_csv

    out = staged.path
    placed = placed_from_option(robot_of(args), args.part_pose, plan, surface, spec=args.cell,
                                out=out, margin=margin_mm * 1e-3,
                                verbose=args.output.shows_text)
    plan, cell = placed.plan, placed.cell
    # Spread: the laser stage draws its maps in a child prepared beside the robot twin.
    with progress() as bar, spread_over(workers):
        bar.step("twin simulate: the robot twin" + (" and the laser" if laser else ""))
        hook = None
        if laser is not None:
            from ..laser.integrate import laser_hook

            hook = laser_hook(plan, surface, cell, out, laser, painter)
        loaded = time.perf_counter()
        result = simulate(plan, surface, cell, margin=margin_mm * 1e-3, dt=dt,
                          gui=args.gui, emulate_scan=hook)
    # The hook holds the laser's prepared scene (its ray caster's structure) and coverage
    # index: dropped before the view copies the part's mesh (the peak at 1 M faces).
    del hook
    simulated = time.perf_counter()
    scan = result.scan_output
    report = {**result.report, **(scan.report if scan else {})}
    # The attitude flown: strokes the placement turned about the fan bisector (plan.json has
    # them unturned); trajectory.csv and the cloud are of the turned ones.
    report["turned_strokes"] = list(placed.turned)
    if scan is None:  # the laser's report has a closed part's sides, with their coverage
        from ..evaluate.sides import sides_report

        report.update(sides_report(plan))
    gate_failures = _gate(args, report, result.ok)
    atomic_write_text(out / "trajectory.csv", trajectory_csv(result.trajectory))
    if not args.no_view:
        from ..evaluate.view3d import write_view

        write_view(out, plan, surface, cell, result.trajectory, report)
    if scan:  # the maps, drawn in the painter while this process wrote the files above
        scan = scan.finished()
        report["laser"] = scan.report["laser"]
    atomic_write_json(out / "report.json", report)
    done = time.perf_counter()
    atomic_write_json(out / "timings.json", {
        "load_s": loaded - start, "simulate_s": simulated - loaded, "write_s": done - simulated,
        "total_s": done - start,
        "wall_over_cycle": (simulated - loaded) / max(result.trajectory.cycle_time_s, 1e-9),
        **(scan.timings if scan else {})})
    staged.commit()
    args.output.text(summary(result.report))
    if scan:
        from ..laser.integrate import summary as laser_summary

        args.output.text(laser_summary(report))
    from ..evaluate.sides import sides_lines

    for line in sides_lines(report):
        args.output.text(line)
    for words in gate_failures:
        args.output.text(f"failed: {words}")
    return args.output.done(0 if report["passed"] else 1, **figures(report, gate_failures),
                            outputs=paths(staged.target, OUTPUTS))


def figures(report: dict, gate_failures: list[str]) -> dict:
    """The --json summary's figures: report.json's SUMMARY_KEYS, the unreachable poses counted
    by reason, each collision's bodies and worst clearance, the gates failed."""
    return {**{key: report[key] for key in SUMMARY_KEYS if key in report},
            "unreachable": dict(sorted(Counter(u["reason"] for u in report["unreachable"])
                                       .items())),
            "collisions": [{"bodies": e["bodies"], "min_clearance_mm": e["min_clearance_mm"],
                            "where_mm": e["where_mm"]} for e in report["collisions"]],
            "tracked_fraction": report.get("tracker", {}).get("tracked_fraction"),
            **({"track": {key: report["track"][key] for key in
                          ("range_mm", "max_speed_ratio", "max_acceleration_ratio",
                           "max_jerk_ratio")}} if "track" in report else {}),
            "gates_failed": gate_failures}


def summary(report: dict) -> str:
    lines = [f"{report['robot']}, part {report['part']} at {report['part_pose']}: "
             f"{report['reachable_fraction']:.1%} of {report['n_viewpoints']} viewpoints "
             f"reachable and clear; cycle {report['cycle_time_s']:.2f} s (scan "
             f"{report['scan_time_s']:.2f} s, transit {report['transit_time_s']:.2f} s); "
             f"max joint speed {report['max_joint_speed_ratio']:.0%} of the limit"]
    if "track" in report:
        track = report["track"]
        lines.append(f"track {track['name']}: follows the laser along {len(track['strokes'])} "
                     f"strokes, from {track['range_mm'][0]:g} to {track['range_mm'][1]:g} mm "
                     f"(travel {track['travel_mm'][0]:g}..{track['travel_mm'][1]:g}); max speed "
                     f"{track['max_speed_ratio']:.0%}, acceleration "
                     f"{track['max_acceleration_ratio']:.0%} of its limits"
                     + ("; BEYOND its travel: unreachable there (track travel), and the laser "
                        "scans nothing there" if track["range_mm"][0] < track["travel_mm"][0]
                        or track["range_mm"][1] > track["travel_mm"][1] else ""))
    if report["scan_samples_over_acceleration"]:
        lines.append(f"strokes: {report['scan_samples_over_acceleration']} samples ask a joint "
                     f"for more than its acceleration limit (up to "
                     f"{max(report['scan_joint_acceleration_ratio']):.1f}x) even with the "
                     "stroke slowed there: unreachable for the controller (see report.json)")
    bad = report["unreachable"]
    if bad:
        reasons = Counter(item["reason"] for item in bad)
        lines.append("unreachable: " + ", ".join(f"{n} x {r}" for r, n in sorted(reasons.items()))
                     + " (poses and runs of samples, see report.json)")
    pairs: dict[tuple[str, str], list[dict]] = {}
    for event in report["collisions"]:
        pairs.setdefault(tuple(event["bodies"]), []).append(event)
    for (a, b), events in sorted(pairs.items(), key=lambda kv: min(
            e["min_clearance_mm"] for e in kv[1])):
        worst = min(events, key=lambda e: e["min_clearance_mm"])
        when = [e["time_s"][0] for e in events if "time_s" in e]
        lines.append(f"collision {a} / {b}: {len(events)} run(s) of samples or viewpoints"
                     + (f", first at t {min(when):.3f} s" if when else "")
                     + f"; worst clearance {worst['min_clearance_mm']:.1f} mm at "
                       f"{worst['where_mm']} mm (robot base)")
    if report["unplanned_transits"]:
        lines.append(f"transits not planned (an end is unreachable): "
                     f"{report['unplanned_transits']}")
    return "\n".join(lines)


def _run_setups(args: argparse.Namespace, plan, surface, staged, laser, margin: float,
                dt: float, start: float, workers: int) -> int:
    """`twin simulate --setups`: search (or read) the set-ups, fly each, merge the clouds."""
    from ..fileio import atomic_write_json
    from ..parallel import spread_over
    from ..pipeline.setups import fly_setups
    from ..pipeline.setups import summary as setups_summary
    from ..progress import progress

    if args.gui:
        raise InputError("--gui flies one set-up: fly it alone (--part-pose)", stage="cli")
    out = staged.path
    flights, unserved = setup_flights(args, plan, surface, margin, out, args.output.text)
    with progress() as bar, spread_over(workers):
        bar.step(f"twin simulate: {len(flights)} set-up(s) in the robot twin"
                 + (" and the laser" if laser else ""))
        report, _ = fly_setups(plan, surface, flights, out, margin=margin, dt=dt,
                               laser=laser, view=not args.no_view, unserved=unserved,
                               spec=args.cell)
    gate_failures = _gate(args, report, report["ok"])
    atomic_write_json(out / "report.json", report)
    atomic_write_json(out / "timings.json", {"total_s": time.perf_counter() - start})
    staged.commit()
    args.output.text(setups_summary(report))
    for words in gate_failures:
        args.output.text(f"failed: {words}")
    return args.output.done(0 if report["passed"] else 1, **figures(report, gate_failures),
                            n_setups=report["n_setups"],
                            setups=report["setups"], overlap=report.get("overlap"),
                            unserved=report["unserved"],
                            outputs=paths(staged.target, OUTPUTS))


def setup_flights(args: argparse.Namespace, plan, surface, margin: float, out: Path | None,
                  say: Callable[[str], None]) -> tuple[list, tuple]:
    """The set-ups a command flies for its --setups (N, auto or a place.json) and --cell (a
    turntable's angles), as twin.place.auto.setup_flights finds them (place.json written into
    `out` where given, the search's summary given to `say`)."""
    from ..place.auto import AUTO, check_scanner, parse_setups
    from ..place.auto import setup_flights as flights_of

    if args.part_pose is not None and str(args.part_pose).strip().lower() != "auto":
        raise InputError("--setups (and a turntable cell) place the part themselves: give "
                         "--part-pose auto or none", stage="cli")
    if args.cell is not None:
        check_scanner(args.cell, plan)
    asked = parse_setups(getattr(args, "setups", None) or AUTO, file=True)
    return flights_of(plan, surface, robot_of(args), args.cell, margin, asked, out, say)


def _gate(args: argparse.Namespace, report: dict[str, Any], ok: bool) -> list[str]:
    """Record the cell file (so the run can be repeated from its own output) and the quality
    gates in `report`, and whether it passed; the gates that failed."""
    if args.cell is not None:
        report["cell_file"] = args.cell.to_dict()
    report["gates"] = gates(report, args.min_coverage / 100.0, args.max_deviation_mm)
    gate_failures = failed(report["gates"])
    report["passed"] = ok and not gate_failures
    return gate_failures
