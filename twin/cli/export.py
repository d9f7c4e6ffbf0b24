"""`twin export`: write a plan in another program's format through an exporter plugin."""

from __future__ import annotations

import argparse
import sys

from .options import (
    add_cell_options,
    add_limit_options,
    apply_limit_options,
    check_out_file,
    check_trajectory_size,
    parse_sets,
    robot_of,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export", help="write a plan as a robot program or trajectory file",
        description="Write PLAN (a plan.json) with the exporter plugin NAME (see 'twin plugins'): "
                    "'rapid' writes an ABB RAPID module, 'csv' and 'json' the timed trajectory. "
                    "Each runs the simulation first, with its default clearance and time step. "
                    "Exit 0: written; 1: something is unreachable or collides, and the module "
                    "is not written (rapid, krl) or the trajectory is written with it (csv, "
                    "json); 2: bad input. With --setups, or a cell file with a turntable, "
                    "rapid and krl write one program of the set-ups: a routine per set-up, "
                    "each with its own work object (base), the turntable's angles as its "
                    "external axis.")
    p.add_argument("plan", metavar="PLAN", help="plan.json written by 'twin plan'")
    p.add_argument("--format", metavar="NAME", required=True, help="exporter name, e.g. rapid")
    p.add_argument("--out", metavar="FILE", required=True, help="output file")
    add_cell_options(p)
    add_limit_options(p)
    p.add_argument("--setups", metavar="N|auto|PLACE.json", default=None,
                   help="the part in set-ups, each from its own seat pose, as twin simulate "
                        "--setups flies them: 'auto' the fewest, N exactly N (searched), or the "
                        "place.json of 'twin place --setups'; a turntable cell is flown so "
                        "without it. Only for program formats (rapid, krl)")
    p.add_argument("--set", metavar="exporter.KEY=VALUE", action="append", default=[],
                   help="an exporter parameter, e.g. exporter.transit_speed=0.3 (repeatable)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..pipeline.simulate import plan_surface, simulate
    from ..place.auto import has_turntable, placed_from_option
    from ..planfile import read_plan
    from ..registry import default_host
    from ..robot.motion import MotionSettings

    out = check_out_file(args.out)
    apply_limit_options(args)
    host = default_host()
    params = parse_sets(args.set, stages=("exporter",))["exporter"]
    exporter = host.create("exporters", args.format, params)
    plan = read_plan(args.plan)
    surface = plan_surface(plan)
    if args.setups is not None or has_turntable(args.cell):
        return _export_setups(args, exporter, plan, surface, out)
    placed = placed_from_option(robot_of(args), args.part_pose, plan, surface, spec=args.cell)
    plan, cell = placed.plan, placed.cell
    context: dict = {"cell": cell}
    ok = True
    if exporter.needs_simulation:
        # A program exporter states the motion it writes, which the twin must time.
        settings = getattr(exporter, "motion_settings", MotionSettings)()
        check_trajectory_size(plan, settings.dt,
                              "re-plan with faster strokes (--set path.speed=...)")
        result = simulate(plan, surface, cell, settings=settings)
        context.update(trajectory=result.trajectory, report=result.report)
        ok = result.ok
    written = exporter.export(plan, out, context)
    print(f"wrote {written}")
    if not ok:
        print(f"twin export: the simulated trajectory is not all reachable and clear; run "
              f"'twin simulate {args.plan} --out DIR' for the diagnosis", file=sys.stderr)
    return 0 if ok else 1


def _export_setups(args: argparse.Namespace, exporter, plan, surface, out) -> int:
    """`twin export --setups` (or a turntable cell): the set-ups searched or read as twin
    simulate --setups does, each flown with the program's motion, one program written."""
    from ..errors import InputError, PlanningError
    from ..pipeline.setup_programs import fly_for_program, setup_problems
    from ..pipeline.turns import setup_turns, turn_problems
    from ..place.auto import cell_margin_mm
    from .simulate import setup_flights

    if not getattr(exporter, "writes_setups", False):
        raise InputError(f"--format {args.format} writes one flight; set-ups are flown one by "
                         "one (twin simulate --setups writes each one's DIR/setup-K/"
                         "trajectory.csv); programs of set-ups: --format rapid or krl",
                         stage="cli")
    check_robot = getattr(exporter, "check_robot", None)
    if check_robot is not None:  # before the set-up search, not minutes after it
        from ..robot.robots import get_robot

        check_robot(get_robot(robot_of(args), mount=plan.scanner.mount))
    spec = args.cell
    margin = cell_margin_mm(spec) * 1e-3
    settings = exporter.motion_settings()
    check_trajectory_size(plan, settings.dt, "re-plan with faster strokes (--set path.speed=...)")
    flights, unserved = setup_flights(args, plan, surface, margin, None, print)
    if unserved:
        raise PlanningError("not written: no set-up serves "
                            + "; ".join(p.label(plan) for p in unserved)
                            + " (twin place --setups says why)", stage="export")
    runs = fly_for_program(plan, surface, flights, settings=settings, margin=margin)
    found = setup_problems(runs)
    turntable = spec.axis("part") if spec is not None else None
    if turntable is not None:  # the program turns it with the robot at home
        found += turn_problems(setup_turns(surface, runs, spec, margin))
    if found:
        raise PlanningError("not written: " + "; ".join(found) + "; run 'twin simulate "
                            "--setups' for the diagnosis", stage="export")
    written = exporter.export(plan, out, {"setups": runs, "turntable": turntable,
                                          "cell": runs[0].cell})
    print(f"wrote {written}: {len(runs)} set-ups"
          + (f", the turntable at {', '.join(f'{r.turntable_deg:g}' for r in runs)} deg"
             if turntable is not None else ""))
    return 0
