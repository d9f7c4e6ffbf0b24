"""`twin simulate --setups`: each set-up flown in the twin from its own seat pose, its cloud
captured there, the clouds merged in the part frame (docs/placement.md, "Set-ups").

Each set-up writes its own run into DIR/setup-K/ (report.json, trajectory.csv, cloud.ply, the
maps and view.html, as a single `twin simulate` would). DIR/cloud.ply is the union of the
set-ups' clouds (each point's `frame` numbered on across the set-ups), DIR/coverage.png its
coverage, and DIR/report.json says, besides the set-ups' figures summed or at their worst:

- `coverage_fraction`, `uncovered_regions`: of the union;
- `setups[k].coverage_fraction`: of set-up k's own cloud;
- `overlap`: the area covered by more than one set-up (mm^2 and percent of the scanned area),
  and by each pair of set-ups: what registering the clouds to each other can use.

The cycle time is the set-ups' cycles summed, with a turntable's turns between them (from
its home through the set-ups' angles and back); re-fixturing the part by hand between set-ups
without one is not counted. A turntable's turns are checked for collisions, the robot at home
(twin.pipeline.turns, `turntable.turns`): a colliding turn makes the run not ok.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..fileio import atomic_write_json, atomic_write_text
from ..place.setups import Piece
from .setup_programs import SetupRun, fly_setup
from .simulate import SCHEMA
from .turns import setup_turns, turn_ends, turns_line

if TYPE_CHECKING:
    from ..laser.integrate import LaserOptions
    from ..model import Plan
    from ..parts.surface import Surface
    from ..robot.cell import Cell
    from ..robot.cell_file import CellSpec

MM = 1e-3


@dataclass(frozen=True, eq=False)
class SetupFlight:
    """A set-up to fly: the cell with the part where it sits for it, its stretches of strokes,
    and what the report says of where it sits besides the seat pose (`about`)."""

    cell: Cell
    pieces: tuple[Piece, ...]
    about: dict[str, Any] = field(default_factory=dict)


def fly_setups(plan: Plan, surface: Surface, setups: Sequence[SetupFlight], out: Path, *,
               margin: float, dt: float, laser: LaserOptions | None, view: bool = True,
               unserved: Sequence[Piece] = (), spec: CellSpec | None = None
               ) -> tuple[dict[str, Any], list[SetupRun]]:
    """Fly every set-up (module docstring), write their folders and the merged cloud into
    `out`, and return report.json's content and each set-up's flight (what a robot program of
    them is written from: twin.pipeline.setup_programs). `unserved`: stretches no set-up
    serves (the run is then not ok). spec : the cell file; where it has a turntable (the axis
    the set-ups' `turntable_deg` turn), its turns (from home through the set-ups and back)
    are timed into the cycle and checked for collisions (twin.pipeline.turns: a colliding
    turn makes the run not ok)."""
    from ..robot.motion import trajectory_csv

    turntable = spec.axis("part") if spec is not None else None
    runs, flights = [], []
    for k, setup in enumerate(setups, 1):
        folder = out / f"setup-{k}"
        folder.mkdir(parents=True, exist_ok=True)
        hook_for = None
        if laser is not None:
            from ..laser.integrate import laser_hook

            def hook_for(flown: Plan, cell=setup.cell, folder=folder):
                return laser_hook(flown, surface, cell, folder, laser)
        flight, result, order, turned = fly_setup(plan, surface, k, setup, margin=margin,
                                                  dt=dt, hook_for=hook_for)
        flights.append(flight)
        flown = flight.plan
        scan = result.scan_output
        report = {**result.report, **(scan.report if scan else {}), "setup": k,
                  **setup.about, "strokes": [p.to_dict(plan) for p in setup.pieces],
                  "turned_strokes": list(turned), "plan_viewpoints": list(order)}
        for u in report["unreachable"]:
            if "viewpoint" in u and order[u["viewpoint"]] >= 0:
                u["plan_viewpoint"] = order[u["viewpoint"]]
        atomic_write_text(folder / "trajectory.csv", trajectory_csv(result.trajectory))
        atomic_write_json(folder / "report.json", report)
        if view:
            from ..evaluate.view3d import write_view

            write_view(folder, flown, surface, setup.cell, result.trajectory, report)
        runs.append(report)
    merged = _merged(plan, runs, unserved)
    if turntable is not None:
        angles = [r["turntable_deg"] for r in runs]
        moves = [turn_time(math.radians(abs(b - a)), turntable.speed, turntable.acceleration)
                 for a, b in turn_ends(turntable, angles)]
        turns = setup_turns(surface, flights, spec, margin)
        merged["turntable"] = {**turntable.to_dict(), "moves_s": [round(t, 6) for t in moves],
                               "time_s": round(sum(moves), 6), "turns": turns}
        merged["cycle_time_s"] = round(merged["cycle_time_s"] + sum(moves), 6)
        merged["ok"] = merged["ok"] and all(t["clear"] for t in turns)
    if laser is not None:
        merged.update(_union(plan, surface, runs, out, laser))
    else:
        from ..evaluate.sides import sides_report

        merged.update(sides_report(plan))
    return merged, flights


def turn_time(distance: float, speed: float, acceleration: float) -> float:
    """The time of a rest-to-rest move over `distance` at most `speed` and `acceleration`
    (a trapezoidal profile; the axis' jerk limit, a few hundredths of a second, left out)."""
    if distance <= 0:
        return 0.0
    ramp = speed * speed / acceleration  # the distance of reaching full speed and stopping
    if distance <= ramp:
        return 2.0 * math.sqrt(distance / acceleration)
    return distance / speed + speed / acceleration


def _merged(plan: Plan, runs: list[dict[str, Any]], unserved: Sequence[Piece]
            ) -> dict[str, Any]:
    """The set-ups' robot figures together: summed, at their worst, or listed with their
    set-up."""
    n_vp = sum(r["n_viewpoints"] for r in runs)
    n_samples = sum(r["n_samples"] for r in runs)
    tagged = {key: [{**item, "setup": r["setup"]} for r in runs for item in r[key]]
              for key in ("unreachable", "collisions")}
    return {
        "schema": SCHEMA,
        "ok": all(r["ok"] for r in runs) and not unserved,
        "robot": runs[0]["robot"], "part": plan.part.name,
        "n_setups": len(runs),
        "setups": [_setup_entry(r) for r in runs],
        "unserved": [p.to_dict(plan) for p in unserved],
        "margin_mm": runs[0]["margin_mm"], "dt_s": runs[0]["dt_s"],
        "n_viewpoints": n_vp, "n_samples": n_samples,
        "reachable_fraction": sum(r["reachable_fraction"] * r["n_viewpoints"]
                                  for r in runs) / max(n_vp, 1),
        "sample_reachable_fraction": sum(r["sample_reachable_fraction"] * r["n_samples"]
                                         for r in runs) / max(n_samples, 1),
        **{key: round(sum(r[key] for r in runs), 6)
           for key in ("cycle_time_s", "scan_time_s", "transit_time_s")},
        "max_joint_speed_ratio": max(r["max_joint_speed_ratio"] for r in runs),
        "scan_samples_over_acceleration": sum(r["scan_samples_over_acceleration"]
                                              for r in runs),
        **tagged,
        "unplanned_transits": [{"setup": r["setup"], "segment": s} for r in runs
                               for s in r["unplanned_transits"]],
        **({"track": _track(runs)} if "track" in runs[0] else {}),
    }


def _track(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """A linear track over the set-ups: the axis, its range and largest ratios over them all,
    and each set-up's own `track` (per stroke, per viewpoint) under `setups`."""
    tracks = [r["track"] for r in runs]
    ranges = np.array([t["range_mm"] for t in tracks])
    ratios = ("max_speed_ratio", "max_acceleration_ratio", "max_jerk_ratio")
    return {**{key: value for key, value in tracks[0].items()
               if key not in ("range_mm", *ratios, "strokes", "viewpoint_mm")},
            "range_mm": [float(ranges[:, 0].min()), float(ranges[:, 1].max())],
            **{key: max(t[key] for t in tracks) for key in ratios},
            "setups": [{"setup": r["setup"], **{key: r["track"][key] for key in
                                                ("range_mm", "strokes", "viewpoint_mm")}}
                       for r in runs]}


SETUP_KEYS = ("part_pose", "ok", "n_viewpoints", "reachable_fraction", "cycle_time_s",
              "points_captured", "coverage_fraction", "max_deviation_mm", "std_deviation_mm")


def _setup_entry(run: dict[str, Any]) -> dict[str, Any]:
    """A set-up's line in the merged report (its own report.json has everything)."""
    return {"setup": run["setup"], "folder": f"setup-{run['setup']}",
            **{key: run[key] for key in SETUP_KEYS if key in run},
            **{key: run[key] for key in run if key.startswith("turntable")},
            "strokes": run["strokes"], "unreachable": len(run["unreachable"]),
            "collisions": len(run["collisions"])}


def _union(plan: Plan, surface: Surface, runs: list[dict[str, Any]], out: Path,
           laser: LaserOptions) -> dict[str, Any]:
    """The union's cloud and coverage, each set-up's coverage and the overlap between them;
    writes out/cloud.ply and out/coverage.png."""
    from ..evaluate.coverage import coverage_from, coverage_map, covered_by, scanned_surface
    from ..evaluate.maps import draw_map
    from ..laser.cloud import Cloud, read_ply, write_ply
    from ..laser.integrate import coverage_faces

    clouds = [read_ply(out / f"setup-{r['setup']}" / "cloud.ply")[0] for r in runs]
    offsets = np.cumsum([0] + [int(c.frame.max()) + 1 if len(c) else 0 for c in clouds[:-1]])
    merged = Cloud(np.concatenate([c.points for c in clouds]),
                   np.concatenate([c.normals for c in clouds]),
                   np.concatenate([c.incidence for c in clouds]),
                   np.concatenate([c.frame + o for c, o in zip(clouds, offsets, strict=True)]))
    write_ply(out / "cloud.ply", merged, unit=surface.unit)
    mesh, min_normal_z = coverage_faces(surface)
    scanned = scanned_surface(mesh, laser.coverage_radius, min_normal_z)
    own = [covered_by(scanned, c.points) for c in clouds]
    union = coverage_from(scanned, np.any(own, axis=0))
    if laser.maps:
        draw_map(coverage_map(union), out / "coverage.png")
    area = scanned.areas
    times = np.sum(own, axis=0)
    total = float(area.sum())
    pairs = [{"setups": [runs[i]["setup"], runs[j]["setup"]],
              "area_mm2": round(float(area[own[i] & own[j]].sum()) / MM**2, 1)}
             for i in range(len(runs)) for j in range(i + 1, len(runs))]
    worst = [r["max_deviation_mm"] for r in runs if r.get("max_deviation_mm") is not None]
    if plan.sides:
        from ..evaluate.sides import sides_of_coverage

        sides = sides_of_coverage(plan, surface, scanned, union.covered)
    else:
        sides = {}
    return {"points_captured": len(merged), **union.to_report(), **sides,
            "overlap": {"area_mm2": round(float(area[times >= 2].sum()) / MM**2, 1),
                        "percent": round(100 * float(area[times >= 2].sum()) / total, 3),
                        "pairs": pairs},
            # The CMM lines' deviation is each point's own: the union's largest is the
            # largest of the set-ups'.
            "max_deviation_mm": max(worst) if worst else None}


def summary(report: dict[str, Any]) -> str:
    """What `twin simulate --setups` prints: a line per set-up, the union, the overlap."""
    lines = [f"{report['robot']}, part {report['part']} in {report['n_setups']} set-up(s): "
             f"{report['reachable_fraction']:.1%} of {report['n_viewpoints']} viewpoints "
             f"reachable and clear; cycle {report['cycle_time_s']:.2f} s over the set-ups "
             f"(scan {report['scan_time_s']:.2f} s, transit {report['transit_time_s']:.2f} s; "
             + (f"the turntable's turns {report['turntable']['time_s']:.2f} s)"
                if "turntable" in report else "re-fixturing not counted)")]
    for s in report["setups"]:
        where = ", ".join(f"{key} {s[key]}" for key in s if key.startswith("turntable"))
        lines.append(f"set-up {s['setup']}: part at {s['part_pose']}"
                     + (f" ({where})" if where else "")
                     + f", {len(s['strokes'])} stroke(s), {s['reachable_fraction']:.1%} "
                       f"reachable and clear, {s['unreachable']} unreachable, "
                       f"{s['collisions']} collision run(s), cycle {s['cycle_time_s']:.2f} s"
                     + (f", coverage {100 * s['coverage_fraction']:.2f} %"
                        if "coverage_fraction" in s else "")
                     + f" ({s['folder']}/)")
    if "track" in report:
        t = report["track"]
        lines.append(f"track {t['name']}: follows the laser in every set-up, from "
                     f"{t['range_mm'][0]:g} to {t['range_mm'][1]:g} mm over them (travel "
                     f"{t['travel_mm'][0]:g}..{t['travel_mm'][1]:g}); max speed "
                     f"{t['max_speed_ratio']:.0%}, acceleration "
                     f"{t['max_acceleration_ratio']:.0%} of its limits")
    if "coverage_fraction" in report:
        o = report["overlap"]
        lines.append(f"union of the set-ups: {report['points_captured']} points, coverage "
                     f"{100 * report['coverage_fraction']:.2f} % "
                     f"({report['uncovered_regions_total']} uncovered regions); overlap "
                     f"{o['area_mm2']:.0f} mm^2 ({o['percent']:.2f} % of the scanned area) "
                     "scanned by more than one set-up")
    from ..evaluate.sides import sides_lines

    lines += sides_lines(report)
    if "turntable" in report:
        turns = report["turntable"]["turns"]
        lines.append(turns_line(turns)
                     + (f" (checked at least every {turns[0]['step_deg']:g} deg: 1 mm at "
                        f"the part's farthest {turns[0]['radius_mm']:.0f} mm from the axis)"
                        if turns else ""))
    if report["unserved"]:
        lines.append("served by no set-up: " + "; ".join(
            f"stroke {p['stroke']}" + (f" ({p['side_name']})" if "side_name" in p else "")
            + f" {p['from_mm']:.0f}..{p['to_mm']:.0f} mm" for p in report["unserved"]))
    return "\n".join(lines)
