"""What every `twin` command pays before it starts: building the parser, loading the plugins and
refusing a bad input import no heavy library (each costs tenths of a second); those are imported
by the code that uses them, when it runs."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("scipy.spatial", "scipy.interpolate", "trimesh", "networkx", "pybullet", "matplotlib",
         "OCP", "cadquery", "dask", "distributed")

PROBE = """
import contextlib, io, json, sys
from twin.cli import build_parser, main
from twin.registry import default_host

build_parser()
host = default_host()
with contextlib.redirect_stderr(io.StringIO()) as err:
    codes = [main(["simulate", sys.argv[1], "--out", sys.argv[2], *laser])
             for laser in ([], ["--no-laser"])]
heavy = sorted(m for m in sys.modules if any(m == h or m.startswith(h + ".") for h in HEAVY))
print(json.dumps({"broken": host.broken, "codes": codes, "err": err.getvalue(), "heavy": heavy,
                  "samplers": host.names("samplers")}))
"""


def test_parser_plugins_and_a_refused_input_import_no_heavy_library(tmp_path):
    code = f"HEAVY = {HEAVY!r}\n{PROBE}"
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "missing.json"),
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    seen = json.loads(proc.stdout)
    assert seen["broken"] == {} and "geodesic" in seen["samplers"]
    assert seen["codes"] == [2, 2] and seen["err"].count("plan file not found") == 2
    assert seen["heavy"] == []



BLAS_PROBE = """
import os, sys
from twin.cli import main
before = "numpy" in sys.modules
main(["parts"])
import numpy  # noqa: F401 - loaded by then; its BLAS read the variable when it loaded
print(before, os.environ.get("OPENBLAS_NUM_THREADS"))
"""


def test_a_command_runs_one_blas_thread_unless_the_user_asks_for_more():
    import os

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    runs = [subprocess.run([sys.executable, "-c", BLAS_PROBE], capture_output=True, text=True,
                           timeout=120, env={**env, **extra})
            for extra in ({}, {"OPENBLAS_NUM_THREADS": "3"})]
    assert [r.returncode for r in runs] == [0, 0], [r.stderr for r in runs]
    assert [r.stdout.split()[-2:] for r in runs] == [["False", "1"], ["False", "3"]]
