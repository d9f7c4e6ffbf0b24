"""`twin place`: search where the part's seat must sit for the robot to fly a plan."""

from __future__ import annotations

import argparse

from .options import add_cell_options, check_out_dir, margin_mm_of, robot_of
from .output import add_output_options, paths


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "place", help="search the part's placement in the cell for a plan",
        description="Search the seat pose (distance in front of the robot, yaw, table height) "
                    "at which every stroke of PLAN is reachable in one IK branch within the "
                    "joint limits, then fly the best in the twin. Writes DIR/place.json and "
                    "DIR/reach_map.png and prints the --part-pose to use. Exit 0: a placement "
                    "serves the plan; 1: none does (place.json says why); 2: bad input.")
    p.add_argument("plan", metavar="PLAN", help="plan.json written by 'twin plan'")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder")
    add_cell_options(p)
    p.add_argument("--margin-mm", type=float, default=None,
                   help="clearance the finalists must keep in the twin, mm (default: the "
                        "--cell file's, else 5)")
    p.add_argument("--finalists", type=int, default=3,
                   help="best distinct candidates flown in the twin, 1..20 (default 3; the "
                        "robot's own default placement is flown besides)")
    p.add_argument("--fixed-attitude", action="store_true",
                   help="fly every stroke with the plan's attitudes (by default a stroke may be "
                        "flown with the scanner turned 180 deg about its fan bisector, which "
                        "draws the same line, where that reaches further or keeps further from "
                        "a joint limit)")
    p.add_argument("--setups", metavar="N|auto", default=None,
                   help="split the plan into set-ups, each scanned from its own seat pose (a "
                        "part no single placement serves): 'auto' the fewest that serve every "
                        "stroke, N exactly N (1..8); place.json records each set-up's pose and "
                        "strokes, for twin simulate --setups DIR/place.json")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..pipeline.simulate import plan_surface
    from ..place.auto import check_scanner, has_turntable, place_plan, summary, write_placement
    from ..planfile import read_plan
    from ..progress import progress

    margin_mm = margin_mm_of(args)
    if not 1 <= args.finalists <= 20:
        raise InputError(f"--finalists must lie in 1..20, got {args.finalists}", stage="cli")
    out = check_out_dir(args.out)
    plan = read_plan(args.plan)
    if args.cell is not None:
        check_scanner(args.cell, plan)
    surface = plan_surface(plan)
    if args.setups is not None or has_turntable(args.cell):
        return _run_setups(args, plan, surface, out, margin_mm)
    with progress() as bar:
        placement, placed = place_plan(plan, surface, robot_of(args), margin=margin_mm * 1e-3,
                                       turn=not args.fixed_attitude, spec=args.cell,
                                       finalists=args.finalists, progress=bar)
    out.mkdir(parents=True, exist_ok=True)
    write_placement(placement, placed.cell, out)
    args.output.text(summary(placement))
    best = placement.best
    flown = best.report or {}
    return args.output.done(
        0 if placement.served else 1, served=placement.served,
        part_pose=placement.to_dict()["part_pose"], candidates_evaluated=placement.evaluated,
        stroke_reach=best.reach, joint_margin=best.joint_margin, turned_strokes=best.turned,
        reachable_fraction=flown.get("reachable_fraction"),
        cycle_time_s=flown.get("cycle_time_s"), why_not=placement.why_not,
        outputs=paths(out, ("place.json", "reach_map.png")))


def _run_setups(args: argparse.Namespace, plan, surface, out, margin_mm: float) -> int:
    from ..pipeline.turns import turn_problems, turns_line
    from ..place.auto import AUTO, parse_setups, place_setups, write_setups
    from ..place.setups import summary
    from ..progress import progress

    count = parse_setups(args.setups or AUTO)
    with progress() as bar:
        placement = place_setups(plan, surface, robot_of(args), margin=margin_mm * 1e-3,
                                 count=count, turn=not args.fixed_attitude, spec=args.cell,
                                 progress=bar)
    out.mkdir(parents=True, exist_ok=True)
    turns = None if placement.turns is None else list(placement.turns)
    write_setups(placement, robot_of(args), out)
    args.output.text(summary(placement))
    colliding = turn_problems(turns or [])
    if turns is not None:
        args.output.text(turns_line(turns))
    found = placement.to_dict()
    return args.output.done(
        0 if placement.served and not colliding else 1, served=placement.served,
        n_setups=found["n_setups"], turntable_turns=turns,
        setups=[{key: s[key] for key in ("part_pose", "strokes", "flown_ok", "cycle_time_s")
                 if key in s} for s in found["setups"]],
        unserved=found["unserved"], candidates_evaluated=placement.evaluated,
        why_not=placement.why_not, outputs=paths(out, ("place.json",)))
