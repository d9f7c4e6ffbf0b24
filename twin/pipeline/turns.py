"""A turntable's turns between set-ups, checked in the twin (docs/placement.md, "On a
turntable").

Between set-ups the robot stands at its home joints while the turntable turns the part from
its home through the set-ups' angles, in their order, and back. Each turn is checked as the
flights are, with the same margin: every robot link against the part, its table and the
obstacles fixed to the seat, and these against the cell's other obstacles, at angles close
enough that the part's farthest point from the axis moves at most twin.sim.world.TURN_STEP
(1 mm) between two of them where a pair is near (twin.sim.world.World.check_turn).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..parts.surface import Surface
    from ..robot.axes import AxisSpec
    from ..robot.cell import Cell
    from ..robot.cell_file import CellSpec
    from .setup_programs import SetupRun


def turn_ends(turntable: AxisSpec, angles_deg: Sequence[float]) -> list[tuple[float, float]]:
    """The turns (from, to) deg: from the turntable's home through `angles_deg` and back."""
    home = float(turntable.to_unit(turntable.home))
    stops = [home, *map(float, angles_deg), home] if len(angles_deg) else []
    return list(itertools.pairwise(stops))


def check_turns(surface: Surface, cell: Cell, cell_deg: float, angles_deg: Sequence[float],
                spec: CellSpec, margin: float, home: np.ndarray | None = None
                ) -> list[dict[str, Any]]:
    """report.json's `turntable.turns`: each turn of `turn_ends`, clear or its contacts.

    cell : a set-up's cell, the part where the turntable stands at `cell_deg` for it.
    spec : the cell file (its turntable, its frame, the obstacles fixed to the seat).
    home : the joints the robot stands at, (6,) or (7,) with a track's position last (a
        flight's home target); the robot's home joints where None.
    """
    from ..sim.world import World

    turntable = spec.axis("part")
    base_T_axis = spec.base_T_cell @ turntable.cell_T_axis
    carried = [o.name for o in spec.obstacles if o.frame == "seat"]
    q = np.asarray(cell.robot.home if home is None else home, dtype=float)
    track = float(q[6]) if len(q) > 6 else None
    out = []
    with World(cell, surface.mesh_arrays()) as world:
        for k, (a, b) in enumerate(turn_ends(turntable, angles_deg)):
            check = world.check_turn(q[:6], base_T_axis, math.radians(a - cell_deg),
                                     math.radians(b - cell_deg), margin, carried, track)
            out.append({
                "turn": k, "from_deg": round(a, 3), "to_deg": round(b, 3),
                "clear": not check.contacts,
                "contacts": [{"bodies": [x, y],
                              "angle_deg": round(cell_deg + math.degrees(angle), 3),
                              "min_clearance_mm": round(d * 1e3, 3),
                              "min_at_deg": round(cell_deg + math.degrees(worst_at), 3)}
                             for x, y, angle, d, worst_at in check.contacts],
                "radius_mm": round(check.radius * 1e3, 1),
                "step_deg": round(math.degrees(check.step), 4)})
    return out


def turn_problems(turns: Sequence[dict[str, Any]]) -> list[str]:
    """A phrase per colliding turn: its ends, its first contact."""
    return [f"turn {t['turn']} ({t['from_deg']:g} -> {t['to_deg']:g} deg): "
            + ", ".join(f"{' / '.join(c['bodies'])} from {c['angle_deg']:g} deg (clearance "
                        f"{c['min_clearance_mm']:g} mm at {c['min_at_deg']:g} deg)"
                        for c in t["contacts"][:3])
            + (f" and {len(t['contacts']) - 3} more pair(s)" if len(t["contacts"]) > 3 else "")
            for t in turns if not t["clear"]]


def setup_turns(surface: Surface, runs: Sequence[SetupRun], spec: CellSpec,
                margin: float) -> list[dict[str, Any]]:
    """check_turns of the set-ups flown (`runs`, in their order), the robot standing at the
    first one's home joints, where it waits while the turntable turns."""
    if not runs:
        return []
    angles = [r.turntable_deg for r in runs]
    return check_turns(surface, runs[0].cell, angles[0], angles, spec, margin,
                       runs[0].trajectory.targets.get("home"))


def turns_line(turns: Sequence[dict[str, Any]]) -> str:
    """The summary's line of the turns: all clear, or each colliding turn."""
    bad = turn_problems(turns)
    return (f"the turntable's {len(turns)} turn(s), the robot at home: "
            + ("; ".join(f"COLLIDES, {words}" for words in bad) if bad else "all clear"))
