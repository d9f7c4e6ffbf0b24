"""The planning pipeline: part -> sections -> viewpoints -> attitudes -> path -> Plan.

Each stage is a component's one method (or the core attitude stage) and returns new objects.
Wall-clock timings are returned beside the plan, never inside it, so that the same inputs and
seed give the same plan file byte for byte.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from ..components import CurveSampler, PathStrategy, Sampler, ViewpointPlanner
from ..evaluate.reconstruction import reconstruction_error
from ..model import MethodChoice, PartInfo, Plan, ScannerSpec
from ..parts.surface import Surface, with_room
from .attitude import attitudes
from .checks import blame, check_placements, check_sections, check_segments, watched

T = TypeVar("T")


@dataclass(frozen=True)
class PlanResult:
    """A plan and how long each stage took (seconds)."""

    plan: Plan
    timings: dict[str, float]


def _run(stage: str, component: Any, timings: dict[str, float], fn: Callable[[], T]) -> T:
    start = time.perf_counter()
    try:
        result = fn()
    except Exception as exc:  # a plugin's own bug: name it, keep the cause for --debug
        error = blame(exc, stage, component)
        if error is exc:
            raise
        raise error from exc
    timings[stage] = time.perf_counter() - start
    return result


def profile_spacing(scanner: ScannerSpec) -> float:
    """The spacing of the scanner's own points along its line at the near end of its range
    (the finest it measures), m: points closer than this on a section measure one spot."""
    width = 2.0 * scanner.near * math.tan(math.radians(scanner.fov_deg) / 2.0)
    return width / max(scanner.points_per_profile - 1, 1)


def room_for_points(surface: Surface, scanner: ScannerSpec, sampler: Sampler) -> Surface:
    """`surface` with a sweep range whose every section has room for the points a section
    carries, each a scanner's point spacing from the next (`with_room`): a round or pointed
    part's end sections are points otherwise. The sampler's own count where no budget is
    set (a sampler that chooses more puts them closer, still ~100x the 1 um duplicate check)."""
    n = sampler.points or (sampler.default_count("section") if isinstance(sampler, CurveSampler)
                           else getattr(sampler, "default_points", CurveSampler.default_points))
    spacing = profile_spacing(scanner)
    need = (f"{n} points {spacing * 1e3:.3g} mm apart (the scanner's point spacing), "
            f"{(n - 1) * spacing * 1e3:.3g} mm")
    return with_room(surface, (n - 1) * spacing, need,
                     "set fewer points (--set sampler.points=K) or check the part's unit (--unit)")


def make_plan(surface: Surface, part: PartInfo, scanner: ScannerSpec, sampler: Sampler,
              planner: ViewpointPlanner, path: PathStrategy, seed: int = 0) -> PlanResult:
    """Run the planning stages on `surface` and assemble the plan."""
    timings: dict[str, float] = {}
    rng = np.random.default_rng(seed)
    surface = room_for_points(surface, scanner, sampler)
    # Each component's output is checked as it enters the pipeline (twin.pipeline.checks).
    sections = _run("sampler", sampler, timings, lambda: check_sections(
        sampler, watched(sampler).sample(surface, scanner, rng), surface))
    result = _run("planner", planner, timings, lambda: check_placements(
        planner.name, planner.plan(sections, scanner), sections, part.bounds[0][2]))
    viewpoints = _run("attitude", None, timings, lambda: attitudes(sections, result.placements))
    segments = _run("path", path, timings, lambda: check_segments(
        path.name, path.order(sections, viewpoints), viewpoints))
    stats = _run("evaluate", None, timings, lambda: reconstruction_error(surface, sections))
    timings["total"] = sum(timings.values())
    plan = Plan(part=part, scanner=scanner,
                methods={"sampler": MethodChoice(sampler.name, sampler.params()),
                         "planner": MethodChoice(planner.name, planner.params()),
                         "path": MethodChoice(path.name, path.params())},
                sections=sections, viewpoints=viewpoints, path=segments,
                uncovered=tuple(sorted(set(result.unseen))), stats_extra=stats, seed=seed)
    return PlanResult(plan, timings)


