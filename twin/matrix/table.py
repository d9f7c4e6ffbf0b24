"""The matrix's table: DIR/table.md, table.csv, table.json, and the same on the terminal.

One row per part x cell x sampler x planner x path, in the order the combinations were built
(parts and cells as given, components in registry or given order), so the files depend only on
the results. An empty cell means the stage that makes the figure did not run (not installed, or
failed before).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..fileio import atomic_write_json, atomic_write_text

SCHEMA = "twin.matrix/1"
# key, header, decimals (None: text or integer)
COLUMNS: tuple[tuple[str, str, int | None], ...] = (
    ("part", "part", None),
    ("cell", "cell", None),
    ("sampler", "sampler", None),
    ("planner", "planner", None),
    ("path", "path", None),
    ("budget", "budget (sections x points)", None),
    ("points", "points", None),
    ("viewpoints", "viewpoints", None),
    ("scan_segments", "scan segments", None),
    ("path_length_mm", "path length (mm)", 1),
    ("planning_time_s", "planning time (s)", 3),
    ("measuring_time_s", "simulated measuring time (s)", 2),
    ("setups", "set-ups", None),
    ("reachable_pct", "reachable %", 1),
    ("collisions", "collisions", None),
    ("coverage_pct", "coverage %", 1),
    ("overlap_pct", "overlap %", 1),
    ("surface_max_mm", "surface max error (mm)", 3),
    ("surface_rmse_mm", "surface RMS error (mm)", 3),
    ("max_deviation_mm", "max deviation (mm)", 4),
    ("max_deviation_mm_ci95", "max deviation ± 95 % (mm)", 4),
    ("std_deviation_mm", "std deviation (mm)", 4),
    ("std_deviation_mm_ci95", "std deviation ± 95 % (mm)", 4),
    ("standoff_error_p95_mm", "stand-off error p95 (mm)", 2),
    ("incidence_p95_deg", "incidence p95 (deg)", 1),
    ("status", "status", None),
    ("reason", "reason", None),
)
# One sentence per column: report.html, table.json and the README say the same.
DEFINITIONS: dict[str, str] = {
    "part": "The part as named (built-in name or file), with a short hash where two parts share "
            "a name.",
    "cell": "The cell the row flies in: a cell file's name (--cells), setups (the part in "
            "set-ups without axes) or default (the default cell, or the --cell file's).",
    "sampler": "The sampler: where the viewpoint planes and the measurement points go.",
    "planner": "The viewpoint planner: where the scanner stands on each plane and what it covers.",
    "path": "The path strategy: the order of the viewpoints in scan strokes and transits.",
    "budget": "Sections x points per section every sampler of the part was asked for (one budget "
              "for all, so methods compare at equal numbers); native: each chose its own count.",
    "points": "Measurement points the sampler placed, over all sections.",
    "viewpoints": "Scanner placements the planner chose.",
    "scan_segments": "Scan strokes of the path.",
    "path_length_mm": "Length of the scanner's path, strokes and transits, in mm.",
    "planning_time_s": "Wall-clock time of planning, sampling to path, in s (differs from run "
                       "to run); the rows of a sampler plan from one sampling, each counting "
                       "its time as measured where it was sampled.",
    "measuring_time_s": "Cycle time of the Ruckig-timed trajectory the robot twin flies, "
                        "transits included, in s (the paper's measuring time).",
    "reachable_pct": "Share of the viewpoints the robot reaches in one IK branch, clear of "
                     "collisions.",
    "collisions": "Runs of trajectory samples where two bodies come closer than the margin.",
    "setups": "Set-ups the part is scanned in: 1 for one seat pose, else a turntable's angles or "
              "the seat poses of set-ups (the measuring time is then their cycles summed with "
              "the turntable's turns; re-fixturing by hand is not counted).",
    "coverage_pct": "Share of the scanned faces' area with a captured point within the coverage "
                    "radius (of the set-ups' clouds together).",
    "overlap_pct": "Share of the scanned faces' area covered by more than one set-up, what "
                   "registering their clouds can use; empty for one set-up.",
    "surface_max_mm": "Largest distance between the exact surface and the surface rebuilt from "
                      "the plan's points by cubic splines (along each section, then across the "
                      "sections), over the whole sweep range, in mm: what the samples can "
                      "describe, free of scanner noise.",
    "surface_rmse_mm": "Root-mean-square of that same distance over the whole sweep range, "
                       "in mm.",
    "max_deviation_mm": "Largest Z deviation of the emulated scan from the CAD surface at the "
                        "5 + 5 CMM-style lines (the paper's figure), in mm; with --seeds N the "
                        "mean over N noise seeds.",
    "max_deviation_mm_ci95": "Half-width of the 95 % Student-t interval of that mean over the "
                             "seeds, in mm (empty with one seed: one noise draw cannot rank).",
    "std_deviation_mm": "Standard deviation of the Z deviations at the CMM-style lines, in mm; "
                        "with --seeds N the mean over the seeds.",
    "std_deviation_mm_ci95": "Half-width of the 95 % Student-t interval of that mean, in mm.",
    "standoff_error_p95_mm": "95th percentile over the captured points of how far the laser's "
                             "range to the point is from the scanner's best stand-off (middle "
                             "of near..far), in mm.",
    "incidence_p95_deg": "95th percentile over the captured points of the angle between the "
                         "laser ray and the surface normal, in degrees.",
    "status": "ok, or the worst of incomplete (points no viewpoint sees), collision, "
              "unreachable and failed (a stage raised, or the sampler broke the budget).",
    "reason": "Why the status is not ok, one line per cause.",
}
KEYS = tuple(key for key, _, _ in COLUMNS)
HEADERS = tuple(header for _, header, _ in COLUMNS)
# Wall-clock figures: they differ from run to run and between executors.
TIMING_KEYS = ("planning_time_s",)
_COUNTS = ("points", "viewpoints", "scan_segments", "collisions", "setups")
_SHORT = {"budget": "budget", "points": "pts", "viewpoints": "vps", "scan_segments": "segs",
          "path_length_mm": "path mm", "planning_time_s": "plan s", "measuring_time_s": "sim s",
          "reachable_pct": "reach %", "collisions": "coll", "coverage_pct": "cov %",
          "setups": "set-ups", "overlap_pct": "overlap %",
          "max_deviation_mm": "max dev mm", "std_deviation_mm": "std dev mm",
          "surface_max_mm": "surf max mm", "surface_rmse_mm": "surf rms mm",
          "max_deviation_mm_ci95": "±", "std_deviation_mm_ci95": "±",
          "standoff_error_p95_mm": "stand-off p95 mm", "incidence_p95_deg": "incid p95 °"}


def cell(row: dict[str, Any], key: str, decimals: int | None) -> str:
    value = row.get(key)
    if value is None:
        return ""
    if decimals is not None and isinstance(value, int | float):
        return f"{value:.{decimals}f}"
    return str(value)


def text_rows(rows: Sequence[dict[str, Any]]) -> list[list[str]]:
    return [[cell(row, key, dec) for key, _, dec in COLUMNS] for row in rows]


def budget_caption(rows: Sequence[dict[str, Any]]) -> str:
    """What the samplers of each part were held to, in a sentence."""
    per_part: dict[str, set[str]] = {}
    for row in rows:
        if row.get("budget"):
            per_part.setdefault(str(row.get("part")), set()).add(str(row["budget"]))
    said = []
    for part, budgets in per_part.items():
        if budgets == {"native"}:
            said.append(f"{part}: native (each sampler chose its own count)")
        else:
            said.append(f"{part}: every sampler at {' / '.join(sorted(budgets))} "
                        "(sections x points per section)")
    return "Sampling budget: " + "; ".join(said) + "." if said else ""


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    caption = budget_caption(rows)
    out = [caption, ""] if caption else []
    out += [line(HEADERS), line(["---"] * len(HEADERS))]
    out += [line(r) for r in text_rows(rows)]
    return "\n".join(out) + "\n"


def csv_text(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(HEADERS)
    writer.writerows(text_rows(rows))
    return buf.getvalue()


def json_data(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    return {"schema": SCHEMA,
            "columns": [{"key": k, "header": h, "definition": DEFINITIONS[k]}
                        for k, h, _ in COLUMNS],
            "rows": [{key: row.get(key) for key in KEYS} for row in rows]}


def write_tables(out: str | Path, rows: Sequence[dict[str, Any]]) -> list[Path]:
    """Write table.md, table.csv and table.json into `out` (atomically, each)."""
    out = Path(out)
    return [atomic_write_text(out / "table.md", markdown(rows)),
            atomic_write_text(out / "table.csv", csv_text(rows)),
            atomic_write_json(out / "table.json", json_data(rows))]


def without_timings(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows with wall-clock figures removed: what must not depend on the executor."""
    return [{k: v for k, v in row.items() if k not in TIMING_KEYS} for row in rows]


def rich_table(rows: Sequence[dict[str, Any]], title: str = ""):
    """The table for the terminal (rich): short headers, status coloured, reasons left out
    (see `reasons`); the part column only when there is more than one part, the intervals only
    when there are some."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=title or None, title_justify="left", show_edge=False, pad_edge=False)
    # The part and cell columns only when they differ between rows; interval columns (--seeds
    # N) and the overlap (set-ups) only when some row has one: the terminal is narrow.
    alike = {k for k in ("part", "cell") if len({row.get(k) for row in rows}) <= 1}
    empty = {k for k in KEYS if (k.endswith("_ci95") or k == "overlap_pct")
             and all(r.get(k) is None for r in rows)}
    shown = [i for i, key in enumerate(KEYS) if key != "reason" and key not in empty | alike]
    for i in shown:
        key, header, dec = COLUMNS[i]
        table.add_column(_SHORT.get(key, header),
                         justify="right" if dec is not None or key in _COUNTS else "left")
    for row, cells in zip(rows, text_rows(rows), strict=True):
        colour = "green" if is_ok(row) else "red"
        cells = [escape(c) for c in cells]
        cells[KEYS.index("status")] = f"[{colour}]{cells[KEYS.index('status')]}[/{colour}]"
        table.add_row(*(cells[i] for i in shown))
    return table


def reasons(rows: Sequence[dict[str, Any]]) -> list[str]:
    """One line per row that has a reason: which combination, and why."""
    several = len({row.get("cell") for row in rows}) > 1
    return [f"{row.get('part')} " + (f"[{row.get('cell')}] " if several else "")
            + f"{row.get('sampler')}/{row.get('planner')}/{row.get('path')}: {row['reason']}"
            for row in rows if row.get("reason")]


def is_ok(row: dict[str, Any]) -> bool:
    return str(row.get("status", "")).startswith("ok")
