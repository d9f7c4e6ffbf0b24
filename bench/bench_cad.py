"""Speed of STEP/IGES parts against the built-in B-splines they were written from.

Each built-in part is written as a STEP solid (parts/export_step.py) and read back; the columns
are bench_parts' (section, 1000-parameter evaluations, the arc table, distance, meshing), so the
rows compare directly, followed by the read time (two reads: see twin.parts.cad._trial_read) and
an equal-arc plan of the default part from both, with the ratio.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench.bench_parts import row
from twin.parts.builtin import builtin_names, load_builtin
from twin.parts.cad import CadSurface
from twin.pipeline.session import plan_part

BUDGET = {"sampler": {"sections": "11", "points": "41"}}


def _seconds(fn) -> tuple[float, object]:
    start = time.perf_counter()
    result = fn()
    return time.perf_counter() - start, result


def main() -> None:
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
