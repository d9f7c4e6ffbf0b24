"""Issue 16's planning aims on large parts, one line each (bench/aims.py), measured on synthetic
parts built here (twin.parts.synthetic): wavy sheets of 400 x 300 mm at 115 k and 200 k faces,
of 450 x 220 mm at 100 k and 1 M faces, and the 400 x 300 mm sheet as a single-face STEP.

Each figure is a whole `twin plan` command as a user runs it (a fresh process, every usable
core): "planning" is its timings.json `total`, "command" its wall time from start to plan.json
written (reading the part included), memory its peak resident size. Planning figures are the
least of `--repeat` runs; the 1 M-face runs are made once. The growth from 100 k to 1 M faces
is judged on the planning times, not the commands' (their start-up does not grow with the
part, and would flatter it). The default part is planned first: times are also given
normalised by its planning time against the issue's (bench/aims.py), and the aims are judged
on those, since a shared machine can be many times slower than the one the issue was measured
on (then the absolute figures say little).

    python -m bench.bench_aims_mesh [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from twin.parts.synthetic import write_sheet_step, write_sheet_stl

from .aims import HEAD, ISSUE_DEFAULT_PLAN_S, aim_line, least_plan, measure_plan, stl_faces

PLAN_S = 1.0
EVAL_SHARE = 0.20
BIG_S = 10.0
BIG_BYTES = 2**30
GEODESIC_S = 2.0
SHEET, STRIP = (400.0, 300.0), (450.0, 220.0)


def _planning(name: str, before: str, before_share: str, part: Path, repeat: int,
              scale: float, note: str = "") -> None:
    run = least_plan(str(part), repeat)
    total, share = run.timings["total"], run.timings["evaluate"] / run.timings["total"]
    aim_line(f"planning {name} <= {PLAN_S:g} s", before, f"{total:.2f} s",
             total * scale <= PLAN_S,
             f"sampler {run.timings['sampler']:.2f} s, command {run.wall:.1f} s, "
             f"CPU {run.cpu:.1f} s{note}",
             f"{total * scale:.2f} s")
    aim_line(f"  its reconstruction evaluation <= {EVAL_SHARE:.0%}", before_share,
             f"{share:.0%} ({run.timings['evaluate']:.2f} s)", share <= EVAL_SHARE)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.bench_aims_mesh")
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs per part up to 200 k faces; the least planning time is kept")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        default = least_plan("freeform-500x250", args.repeat)
        scale = ISSUE_DEFAULT_PLAN_S / default.timings["total"]
        print(f"default part: planning {default.timings['total']:.2f} s, command "
              f"{default.wall:.1f} s (issue 16: planning 0.6-1.0 s, command 2.3 s): times "
              f"normalised x{scale:.2f}, aims judged on those")
        print(HEAD)
        sheet = write_sheet_stl(folder / "sheet-115k.stl", 115_000, SHEET)
        _planning(f"{stl_faces(sheet) // 1000} k-face STL", "1.5 s", "39 % (0.58 s)", sheet,
                  args.repeat, scale)
        fine = write_sheet_stl(folder / "sheet-200k.stl", 200_000, SHEET)
        _planning(f"{stl_faces(fine) // 1000} k-face STL", "-", "-", fine, args.repeat, scale)
        try:
            step = write_sheet_step(folder / "sheet.step", SHEET)
        except Exception as exc:  # no OpenCascade: the cad extra is not installed
            aim_line(f"planning single-face STEP <= {PLAN_S:g} s", "5.2 s", "-", None,
                     f"not measured: {exc}")
        else:
            # The sheet is one untrimmed face with x constant along v: its sections are whole
            # iso-lines, cut without OpenCascade (twin.parts.cad); a trimmed face, or one
            # turned in the file, takes the general plane solve, ~10x the cost a section.
            _planning("single-face STEP", "5.2 s", "54 % (2.8 s)", step, args.repeat, scale,
                      "; an untrimmed iso-parametric face (a trimmed one: ~10x a section)")

        geodesic = least_plan(str(sheet), args.repeat, "--sampler", "geodesic")
        seconds = geodesic.timings["sampler"]
        aim_line(f"geodesic sampler, {stl_faces(sheet) // 1000} k-face STL <= {GEODESIC_S:g} s",
                 "6.9 s", f"{seconds:.2f} s", seconds * scale <= GEODESIC_S,
                 normalised=f"{seconds * scale:.2f} s")

        small = write_sheet_stl(folder / "strip-100k.stl", 100_000, STRIP)
        big = write_sheet_stl(folder / "strip-1m.stl", 1_000_000, STRIP)
        n0, n1 = stl_faces(small), stl_faces(big)
        run0, run1 = least_plan(str(small), args.repeat), measure_plan(str(big))
        aim_line(f"{n1 / 1e6:.2g} M-face STL: load + plan (command) <= {BIG_S:g} s", "50 s",
                 f"{run1.wall:.1f} s", run1.wall * scale <= BIG_S,
                 f"planning {run1.timings['total']:.2f} s, of it evaluation "
                 f"{run1.timings['evaluate']:.2f} s; command CPU {run1.cpu:.1f} s",
                 f"{run1.wall * scale:.1f} s")
        aim_line(f"  its peak memory <= {BIG_BYTES / 2**30:g} GB", "0.9 GB",
                 f"{run1.peak_bytes / 2**30:.2f} GB", run1.peak_bytes <= BIG_BYTES)
        # On the planning times: a command's wall time holds seconds of start-up that do not
        # grow with the part, and would flatter the ratio.
        p0, p1 = run0.timings["total"], run1.timings["total"]
        growth, nlogn = p1 / p0, n1 * math.log(n1) / (n0 * math.log(n0))
        aim_line(f"  growth {n0 // 1000} k -> {n1 / 1e6:.2g} M faces <= n log n (x{nlogn:.1f})",
                 "x16 for x8.7 faces", f"x{growth:.1f} ({p0:.2f} -> {p1:.2f} s)",
                 growth <= nlogn,
                 f"planning times, {n0 // 1000} k the least of {args.repeat}; command wall "
                 f"times x{run1.wall / run0.wall:.1f} ({run0.wall:.1f} -> {run1.wall:.1f} s)")


if __name__ == "__main__":
    main()
