"""Run one combination into its own folder, and tell a finished folder from an unfinished one.

DIR/<part>/<sampler>__<planner>__<path>/ receives plan.json, report.json, cloud.ply, coverage.png,
deviation.png, preview.json and pictures.json (the cloud and the maps as report.html embeds
them), program.mod (RAPID) and timings.json (no laser files with --no-laser), each written
atomically, then `done.json` (the content key, the files and the table row) LAST.
A folder is finished only when its done.json parses, carries the current key and every file it
lists exists: a run killed at any instant leaves either a finished folder or one that the next
run redoes from scratch.

A stage that fails does not stop the matrix: the row gets a status and a one-line reason.
Statuses, worst first: failed (a stage raised; a sampler off the budget is refused by the
pipeline's plugin checks, twin.pipeline.checks), unreachable (the robot cannot fly every pose),
collision, incomplete (points no viewpoint can see), ok.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import TwinError
from ..fileio import atomic_write_json
from .combos import Combo
from .figures import cloud_figures, seeds_summary
from .report_html import write_pictures, write_preview
from .sampling import FOLDER, SharedSampling
from .table import KEYS

DONE = "done.json"
DONE_SCHEMA = "twin.matrix-done/1"
STATUS_ORDER = ("failed", "unreachable", "collision", "incomplete", "ok")
PROGRAM_EXPORTER = "rapid"
MAX_REASON = 300


def finished_row(out: str | Path, combo: Combo) -> dict[str, Any] | None:
    """The row of a folder finished for `combo`'s current key, else None."""
    folder = Path(out) / combo.folder
    try:
        data = json.loads((folder / DONE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not (isinstance(data, dict) and data.get("schema") == DONE_SCHEMA
            and data.get("key") == combo.key and isinstance(data.get("row"), dict)
            and isinstance(data.get("files"), list)):
        return None
    if not all((folder / str(name)).is_file() for name in data["files"]):
        return None
    return data["row"]


def one_line(exc: BaseException) -> str:
    """An error as one line: the tool's own message, or a plugin's exception with its type."""
    text = str(exc) if isinstance(exc, TwinError) else f"{type(exc).__name__}: {exc}"
    text = " ".join(text.split()) or type(exc).__name__
    return text if len(text) <= MAX_REASON else text[:MAX_REASON - 1] + "…"


class _Row:
    """The row being filled in, with the worst status seen so far and its reasons."""

    def __init__(self, combo: Combo) -> None:
        self.values: dict[str, Any] = {**{k: None for k in KEYS if k not in ("status", "reason")},
                                       **combo.ident}
        self.status = "ok"
        self.reasons: list[str] = []

    def flag(self, status: str, reason: str) -> None:
        if STATUS_ORDER.index(status) < STATUS_ORDER.index(self.status):
            self.status = status
        self.reasons.append(reason)

    def finish(self) -> dict[str, Any]:
        return {**self.values, "status": self.status, "reason": "; ".join(self.reasons)}


def run_combo(combo: Combo, out: str) -> dict[str, Any]:
    """Run `combo` into its folder under `out` and return its table row (never raises on a
    stage's failure: that becomes the row's status)."""
    from ..robot.robots import adopt_robots

    adopt_robots(combo.settings.robots)
    folder = Path(out) / combo.folder
    # The marker goes first so that nothing stale is ever taken for this run's result.
    (folder / DONE).unlink(missing_ok=True)
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True, exist_ok=True)
    row, files, timings = _Row(combo), [], {}
    try:
        _run_stages(combo, folder, row, files, timings, SharedSampling(Path(out) / FOLDER))
    except Exception as exc:  # a plugin's bug or a stage's refusal: this row only
        row.flag("failed", one_line(exc))
    atomic_write_json(folder / "timings.json", timings)
    files.append("timings.json")
    result = row.finish()
    atomic_write_json(folder / DONE, {"schema": DONE_SCHEMA, "key": combo.key,
                                      "files": files, "row": result})
    return result


def _timed(timings: dict[str, float], name: str, fn, *args, **kwargs):
    start = time.perf_counter()
    try:
        return fn(*args, **kwargs)
    finally:
        timings[name] = time.perf_counter() - start


def _run_stages(combo: Combo, folder: Path, row: _Row, files: list[str],
                timings: dict[str, float], shared: SharedSampling) -> None:
    from ..pipeline.session import plan_part
    from ..pipeline.simulate import plan_surface
    from ..planfile import write_plan
    from ..registry import default_host

    s = combo.settings
    result = _timed(timings, "plan_s", plan_part, combo.part, unit=s.unit, faces=s.faces,
                    scanner=s.scanner, scanner_file=s.scanner_file, methods=combo.methods,
                    params=combo.params, seed=s.seed, host=shared.host(default_host()))
    plan = result.plan
    write_plan(plan, folder / "plan.json")
    files.append("plan.json")
    timings.update({f"plan.{k}": v for k, v in result.timings.items()})
    # The sections may come from the row that sampled them (twin.matrix.sampling): the
    # planning time counts the sampler's time as measured there.
    timings["plan.sampler_own"] = shared.seconds
    planning = result.timings["total"] - result.timings.get("sampler", 0.0) + shared.seconds
    stats = plan.stats
    row.values.update(points=stats["n_points"],
                      viewpoints=stats["n_viewpoints"], scan_segments=stats["n_scan_segments"],
                      path_length_mm=round(stats["path_length"] * 1e3, 3),
                      planning_time_s=round(planning, 4),
                      **{key: None if stats.get(key) is None else round(stats[key], 4)
                         for key in ("surface_max_mm", "surface_rmse_mm")})
    if plan.uncovered:
        row.flag("incomplete", f"{len(plan.uncovered)} point(s) no viewpoint can see")
    # The plan's own faces: a mesh part planned levelled scans those facing its planning +Z.
    surface = plan_surface(plan)
    _simulate(combo, plan, surface, folder, row, files, timings)


def _seeds_hook(plan, surface, cell, folder: Path, options, seeds: int):
    """The laser hook of a matrix run: the scan emulated with `seeds` noise seeds in the one
    robot twin (its trajectory and occluding links do not depend on the noise). The first seed
    writes the cloud and maps; the others only add their deviation figures, under "seeds"."""
    import dataclasses
    import tempfile

    from ..laser.integrate import (
        LaserOutcome,
        check_ray_budget,
        prepare_static,
        scan_and_evaluate,
    )

    check_ray_budget(plan, options)
    prepared = prepare_static(surface, cell, options)
    first = plan.seed if options.seed is None else options.seed

    def hook(world, trajectory) -> LaserOutcome:
        outcome = scan_and_evaluate(plan, surface, cell, trajectory, folder, options, world,
                                    prepared)
        reports = [outcome.report]
        quiet = dataclasses.replace(prepared, painter=None)
        for seed in range(first + 1, first + seeds):
            again = dataclasses.replace(options, seed=seed, tracker=False, maps=False)
            with tempfile.TemporaryDirectory() as scratch:
                reports.append(scan_and_evaluate(plan, surface, cell, trajectory, scratch,
                                                 again, world, quiet).report)
        per_seed = [{"seed": r["laser"]["seed"],
                     **{k: r.get(k) for k in ("max_deviation_mm", "std_deviation_mm")}}
                    for r in reports]
        return LaserOutcome({**outcome.report, "seeds": per_seed}, outcome.timings)

    return hook


def _simulate(combo: Combo, plan, surface, folder: Path, row: _Row, files: list[str],
              timings: dict[str, float]) -> None:
    from ..pipeline.simulate import simulate
    from ..place.auto import placed_from_option
    from ..robot.robots import DEFAULT_ROBOT

    s = combo.settings
    if combo.layout.setups:
        _simulate_setups(combo, plan, surface, folder, row, files, timings)
        return
    row.values["setups"] = 1
    # --part-pose auto: each row's plan is placed for itself (its place.json in its folder).
    placed = placed_from_option(s.robot or DEFAULT_ROBOT, s.part_pose, plan, surface,
                                spec=combo.layout.spec, out=folder, verbose=False)
    plan, cell = placed.plan, placed.cell
    hook = (None if s.laser is None
            else _seeds_hook(plan, surface, cell, folder, s.laser, s.seeds))
    sim = _timed(timings, "simulate_s", simulate, plan, surface, cell, emulate_scan=hook)
    report = dict(sim.report)
    if sim.scan_output is not None:
        report.update(sim.scan_output.report)
        timings.update({f"laser.{k}": v for k, v in sim.scan_output.timings.items()})
        files += sorted(report["laser"]["files"].values())
        from ..laser.cloud import read_ply

        cloud = read_ply(folder / "cloud.ply")[0]
        row.values.update(_cloud_figures(cloud, plan, sim.trajectory, s.laser))
        preview = write_preview(folder, cloud)
        if preview is not None:
            files.append(preview.name)
        _pictures(folder, files)
    atomic_write_json(folder / "report.json", report)
    files.append("report.json")
    _fill_simulation(row, report)
    _fill_laser(row, report)
    _program(plan, cell, sim, folder, row, files, timings)


def _pictures(folder: Path, files: list[str]) -> None:
    """The row's maps as report.html embeds them (report_html.write_pictures)."""
    pictures = write_pictures(folder)
    if pictures is not None:
        files.append(pictures.name)


def _cloud_figures(cloud, plan, trajectory, options) -> dict[str, float | None]:
    """Stand-off and incidence over the first seed's cloud, from its profiles' laser origins
    (the frames the emulation cast from, those with an IK solution)."""
    from ..laser.integrate import laser_frames

    scanner = options.emulated_scanner(plan.scanner)
    _, frames, joints = laser_frames(trajectory, scanner.profile_rate_hz, options.laser_during)
    origins = frames[~np.isnan(joints).any(axis=1), :3, 3]
    figures = cloud_figures(cloud.points, cloud.frame, cloud.incidence, origins, scanner.best)
    return {k: None if v is None else round(v, 3) for k, v in figures.items()}


def _simulate_setups(combo: Combo, plan, surface, folder: Path, row: _Row, files: list[str],
                     timings: dict[str, float]) -> None:
    """A row flown in set-ups (a turntable's angles, or seat poses): searched and flown as
    `twin simulate --setups auto` does, the clouds merged; the program of all set-ups."""
    from ..pipeline.setups import fly_setups
    from ..pipeline.simulate import DEFAULT_MARGIN
    from ..place.auto import setup_flights
    from ..robot.robots import DEFAULT_ROBOT

    s, spec = combo.settings, combo.layout.spec
    robot = s.robot or (spec.robot if spec is not None else None) or DEFAULT_ROBOT
    margin = (spec.margin_mm * 1e-3 if spec is not None and spec.margin_mm is not None
              else DEFAULT_MARGIN)
    flights, unserved = _timed(timings, "place_s", setup_flights, plan, surface, robot, spec,
                               margin, None, folder)
    files.append("place.json")
    turntable = spec.axis("part") if spec is not None else None
    report, runs = _timed(timings, "simulate_s", fly_setups, plan, surface, flights, folder,
                    margin=margin, dt=0.004, laser=s.laser, view=False, unserved=unserved,
                    spec=spec)
    atomic_write_json(folder / "report.json", report)
    files += ["report.json", *(f"{r['folder']}/report.json" for r in report["setups"]),
              *(name for name in ("cloud.ply", "coverage.png") if (folder / name).is_file())]
    _pictures(folder, files)
    row.values.update(setups=report["n_setups"],
                      overlap_pct=(report["overlap"]["percent"] if report.get("overlap")
                                   and report["n_setups"] > 1 else None))
    if unserved:
        row.flag("unreachable", "no set-up serves "
                 + "; ".join(p.label(plan) for p in unserved))
    _fill_simulation(row, report)
    _fill_laser(row, report)

    if not report["ok"]:
        return  # no program of set-ups that do not fly (the status says why)
    # the program of the flights the row's figures are of, as a single run's row writes it
    _program(plan, None, None, folder, row, files, timings,
             {"setups": runs, "turntable": turntable})


def _program_exporter():
    from ..registry import default_host

    host = default_host()
    if PROGRAM_EXPORTER not in host.names("exporters"):
        return None
    return host.create("exporters", PROGRAM_EXPORTER)


def _program(plan, cell, sim, folder: Path, row: _Row, files: list[str],
             timings: dict[str, float], setups=None) -> None:
    """The robot program (RAPID), when the exporter is installed; `setups`: the context of a
    set-ups program (their flights) instead of `cell` and `sim`."""
    exporter = _program_exporter()
    if exporter is None:
        return
    name = f"program{exporter.suffix}"
    try:
        context = (setups if setups is not None else
                   {"cell": cell, "trajectory": sim.trajectory, "report": sim.report})
        _timed(timings, "program_s", exporter.export, plan, folder / name, context)
    except TwinError as exc:
        # Where the robot cannot fly the plan the status says so already; the reason adds why
        # there is no program.
        row.flag("failed" if row.status == "ok" else row.status, f"program: {one_line(exc)}")
        return
    files.append(name)


def _fill_simulation(row: _Row, report: dict[str, Any]) -> None:
    row.values.update(measuring_time_s=round(report["cycle_time_s"], 3),
                      reachable_pct=round(100.0 * report["reachable_fraction"], 2),
                      collisions=len(report["collisions"]))
    from ..pipeline.simulate import problems

    found = problems(report)
    where = [found[kind] for kind in ("unreachable", "transit") if kind in found]
    if where:
        row.flag("unreachable", " and ".join(where))
    for kind in ("collision", "turn"):
        if kind in found:
            row.flag("collision", found[kind])


def _fill_laser(row: _Row, report: dict[str, Any]) -> None:
    if "coverage_fraction" in report:
        row.values["coverage_pct"] = round(100.0 * report["coverage_fraction"], 2)
    for key, value in seeds_summary(report.get("seeds", [report])).items():
        row.values[key] = None if value is None else round(value, 4)
