"""What report.json says of a closed part scanned side by side (twin.parts.sides): each side's
strokes and coverage, and the faces left out (the seat), so that a coverage of the sides is
never read as one of the whole part."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .maps import MM

if TYPE_CHECKING:
    from ..model import Plan
    from ..parts.sides import SidedSurface
    from .coverage import ScannedSurface


def split_sides_of(surface: SidedSurface, scanned: ScannedSurface) -> np.ndarray:
    """(f,) int: the side (index into surface.split.sides) of each of `scanned`'s split faces,
    made from the surface's scanned faces (twin.laser.integrate.coverage_faces)."""
    kept = np.flatnonzero(surface.split.scanned)  # scanned face i is the whole mesh's kept[i]
    label = np.full(len(surface.split.outward), -1)
    for k, side in enumerate(surface.split.sides):
        label[side.faces] = k
    return label[kept[scanned.split.split_origin()]]


def sides_report(plan: Plan, coverage: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                 ) -> dict[str, Any]:
    """report.json's `sides` and `unscanned` for a plan with sides ({} without).

    coverage : (side of each split face, its area, whether it is covered), from
        `split_sides_of` and the laser's cloud: each side's coverage fraction.
    """
    if not plan.sides:
        return {}
    strokes: dict[int, list[int]] = {}
    for k, seg in enumerate(plan.scan_segments):
        strokes.setdefault(plan.side_of_segment(seg), []).append(k)
    sides = []
    for k, side in enumerate(plan.sides):
        entry: dict[str, Any] = {"side": k, "name": side.name,
                                 "direction": [round(float(c), 6) for c in side.direction],
                                 "area_mm2": round(side.area / MM**2, 1),
                                 "strokes": strokes.get(k, [])}
        if coverage is not None:
            label, area, covered = coverage
            mine = label == k
            entry["coverage_fraction"] = round(float(area[mine & covered].sum())
                                               / max(float(area[mine].sum()), 1e-300), 6)
        sides.append(entry)
    return {"sides": sides,
            "unscanned": [{"what": u.what, "area_mm2": round(u.area / MM**2, 1),
                           "share": round(u.share, 6), "faces": u.faces,
                           "why": ("faces down, and the part rests on it" if u.what == "seat"
                                   else "faces down: no scanner above the table sees it")}
                          for u in plan.unscanned],
            "coverage_of": "the sides (the unscanned faces are left out)"}


def sides_lines(report: dict[str, Any]) -> list[str]:
    """The summary's lines on the sides: each with its coverage, then what is left out."""
    if "sides" not in report:
        return []
    shown = ", ".join(f"{s['name']} {100 * s['coverage_fraction']:.1f} %"
                      if "coverage_fraction" in s else s["name"] for s in report["sides"])
    lines = [f"sides ({len(report['sides'])}): {shown}"]
    for u in report["unscanned"]:
        lines.append(f"not scanned: the {u['what']}, {u['area_mm2']:.0f} mm^2 "
                     f"({100 * u['share']:.1f} % of the part's area): it {u['why']}; "
                     "coverage is of the sides")
    return lines


def sides_of_coverage(plan: Plan, surface: SidedSurface, scanned: ScannedSurface,
                      covered: np.ndarray) -> dict[str, Any]:
    """`sides_report` with each side's coverage: `covered` (f,) bool per split face of
    `scanned`."""
    return sides_report(plan, (split_sides_of(surface, scanned), scanned.areas, covered))
