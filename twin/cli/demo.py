"""`twin demo`: the matrix of every registered sampler, planner and path on the default part.

It is `twin matrix` with its own defaults, chosen to keep the whole matrix short (every matrix
option still applies and overrides them):

- every sampler at the budget of the paper's reading here, 11 planes x 41 points per plane
  (`twin matrix` takes the default sampler's own count instead; --budget overrides);
- the laser emulated sparser than the scanner works (20 profiles/s of 160 points instead of
  100/s of 800) with the coverage radius raised to 3 mm to match the profile spacing. The
  per-point-cone baseline needs a scan stroke per point of a section: ~20x the scan time of the
  viewable-cone plans, and at full density its clouds alone run to gigabytes.

What it costs (issue 16, measured on a shared 2-core machine at load 3-7): 30 rows, ~133 CPU
seconds for the whole command (~181 before the motion and sampling work of the issue), so at
least ~67 s on two idle cores against the issue's aim of 35 s. Run one after another in one
process, the rows take ~103 CPU s: a viewable-cone row ~1.2 CPU s, a per-point-cone row ~4.5-7
(median 5.5) for its ~470 s cycle of ~118 000 samples at 4 ms: the motion timed and solved at
every sample and every 0.2 mm of path (~2 CPU s: IK and the branch choice along each stroke,
the Ruckig speed profile, the tilt search), the laser over its 2.6 M rays (~2, twin/laser),
the clearance check (~0.75, twin/sim) and the maps (~0.45). The 15 per-point-cone rows alone
need ~85 CPU s, more than the aim: the demo still runs every row (the issue's 24, without
error-driven, would save a fifth), and only dropping the paper's baseline planner would come
near 35 s. A part's sampler samples once for all its rows (twin.matrix.sampling).
"""

from __future__ import annotations

import argparse

DEFAULT_OUT = "out/demo"
DEMO_BUDGET = "11x41"
DEMO_LASER = {"profile_rate_hz": 20.0, "points_per_profile": 160, "coverage_radius_mm": 3.0}


def add_parser(sub: argparse._SubParsersAction) -> None:
    from .matrix import EPILOG, add_matrix_options, run

    p = sub.add_parser("demo", help="run the matrix of all methods on the default part",
                       description="Every registered sampler x planner x path on the default "
                                   "part, robot and scanner, at an equal sampling budget and a "
                                   "sparse laser emulation: prints the table and says where "
                                   "report.html is.",
                       epilog=EPILOG, conflict_handler="resolve")
    add_matrix_options(p)
    p.add_argument("--out", metavar="DIR", default=DEFAULT_OUT,
                   help=f"output folder (default {DEFAULT_OUT})")
    p.set_defaults(run=run, budget=DEMO_BUDGET, **DEMO_LASER)
