"""Speed of STEP/IGES parts against the built-in B-splines they were written from.

Each built-in part is written as a STEP solid (parts/export_step.py) and read back; the columns
are bench_parts' (section, 1000-parameter evaluations, the arc table, distance, meshing), so the
rows compare directly, followed by the read time (two reads: see twin.parts.cad._trial_read) and
an equal-arc plan of the default part from both, with the ratio.

Then issue 16's STEP aim per kind of face (twin_parts.export_step.general_face_shapes: turned
and trimmed, the same at a second size, notched, drilled, a half cylinder; and the default part
as STEP, whose planes are iso-lines): CPU per section (a plane's cut alone, and the cut with the
arc table, 1025 points and their curvature, as a sampler asks), then a whole `twin plan` at the
default budget as bench_aims_mesh measures it (planning `total` normalised by the default
part's, and the evaluation's share). `--general` runs only these.

    python -m bench.bench_cad [--general] [--repeat 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.aims import HEAD, ISSUE_DEFAULT_PLAN_S, aim_line, least_plan
from bench.bench_aims_mesh import _planning
from bench.bench_parts import row
from twin.parts.builtin import builtin_names, load_builtin
from twin.parts.cad import CadSurface
from twin.pipeline.session import plan_part

BUDGET = {"sampler": {"sections": "11", "points": "41"}}


def _seconds(fn) -> tuple[float, object]:
    start = time.perf_counter()
    result = fn()
    return time.perf_counter() - start, result


# Planning `total` before the general cut (main at cf02e00), normalised as bench_aims_mesh does,
# from fresh `twin plan` runs at load ~9 (command CPU: 5.7, -, -, 12.3, 16.4, 6.8, 10.3 s): the
# turned faces failed (a point 1.2-1.4e-6 m off its plane).
BEFORE = {"iso-lines (default)": "0.83 s", "turned": "fails", "turned-wavy": "fails",
          "notched": "3.86 s", "drilled": "5.94 s", "cylinder": "2.10 s", "bent": "3.27 s"}


def section_cpu_ms(surface, planes: int = 21) -> tuple[float, float]:
    """CPU ms per section at `planes` planes inside the sweep: the cut alone, and the cut with
    the arc table, 1025 points and their curvature."""
    x0, x1 = surface.sweep_range()
    xs = np.linspace(x0, x1, planes + 2)[1:-1]
    surface.section(float(xs[0])).arc_length(np.ones(1))  # imports, cached grids
    start = time.process_time()
    for x in xs:
        surface.section(float(x))
    cut = time.process_time() - start
    start = time.process_time()
    for x in xs:
        curve = surface.section(float(x))
        t = curve.param_at_arc(np.linspace(0.0, curve.length, 1025))
        curve.points(t)
        curve.curvature(t)
    return 1e3 * cut / planes, 1e3 * (time.process_time() - start) / planes


def general(repeat: int) -> None:
    from twin.parts.cad import write_cad
    from twin_parts.export_step import export, general_face_shapes

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = {"iso-lines (default)": export(builtin_names()[0], folder)}
        files |= {kind: write_cad(shape, folder / f"{kind}.step")
                  for kind, shape in general_face_shapes().items()}
        print("STEP faces, CPU ms per section (cut | cut + arc table + 1025 points, curvature)")
        for kind, path in files.items():
            cut, whole = section_cpu_ms(CadSurface.from_file(path))
            print(f"{kind:>20} {cut:8.2f} {whole:8.2f}")
        default = least_plan("freeform-500x250", repeat)
        scale = ISSUE_DEFAULT_PLAN_S / default.timings["total"]
        print(f"default part: planning {default.timings['total']:.2f} s: times normalised "
              f"x{scale:.2f}")
        print(HEAD)
        for kind, path in files.items():
            try:
                _planning(f"STEP {kind}", BEFORE[kind], "-", path, repeat, scale)
            except RuntimeError as exc:  # the command failed: said, not hidden
                aim_line(f"planning STEP {kind} <= 1 s", BEFORE[kind], "fails", False,
                         str(exc).rsplit(": ", 1)[-1][:80])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.bench_cad")
    parser.add_argument("--general", action="store_true", help="only the general faces")
    parser.add_argument("--repeat", type=int, default=1, help="plans per face, the least kept")
    args = parser.parse_args(argv)
    if not args.general:
        built_in()
    general(args.repeat)


def built_in() -> None:
    from twin_parts.export_step import export

    print("ms (best of repeats); evaluations of 1000 parameters unless named")
    heads = ("section", "points", "derivs", "normals", "kappa", "arc 4097", "dist 1000", "mesh")
    print(f"{'part':>18} " + " ".join(f"{h:>9}" for h in heads))
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        for name in builtin_names():
            paths[name] = export(name, Path(tmp))
            part = load_builtin(name)
            mesh_s, _ = _seconds(part.to_mesh)
            row(name, part, 1e3 * mesh_s)
            read_s, cad = _seconds(lambda p=paths[name]: CadSurface.from_file(p))
            mesh_s, _ = _seconds(cad.to_mesh)
            row(f"{name[:13]} STEP", cad, 1e3 * mesh_s)
            print(f"{'':>18} read {read_s:.3f} s, {paths[name].stat().st_size // 1024} KiB")
        default = builtin_names()[0]
        methods = {"sampler": "equal-arc"}
        ref_s, _ = _seconds(lambda: plan_part(None, methods=methods, params=BUDGET))
        cad_s, _ = _seconds(lambda: plan_part(str(paths[default]), methods=methods,
                                              params=BUDGET))
        print(f"equal-arc plan 11 x 41 of {default}: built-in {ref_s:.2f} s, "
              f"STEP {cad_s:.2f} s (x{cad_s / ref_s:.1f}, reading included)")


if __name__ == "__main__":
    main()
