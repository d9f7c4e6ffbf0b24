"""The same inputs and seed give byte-identical plan.json and report.json, across processes,
and the same files on one worker as on two (on two, `twin simulate` draws its maps in a child).

Wall-clock timings go to timings.json beside them, so they cannot break this.
"""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

from helpers import run_twin

PLAN = ["plan", "--seed", "7", "--set", "sampler.sections=3", "--set", "sampler.points=9"]


def _twice(tmp_path, name: str, args_of, workers: tuple[str, str] = ("1", "2")) -> list:
    outs = [tmp_path / f"{name}-{k}" for k in range(2)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(
            lambda out, n: run_twin(*args_of(out), "--out", str(out), env={"TWIN_WORKERS": n}),
            outs, workers))
    for r in results:
        assert r.returncode in (0, 1), r.stderr  # 1: written, but incomplete
    return outs


def test_plan_and_report_are_byte_identical_across_processes(tmp_path):
    plans = _twice(tmp_path, "plan", lambda out: PLAN)
    a, b = ((p / "plan.json").read_bytes() for p in plans)
    assert a == b
    assert all((p / "timings.json").is_file() for p in plans)
    assert "total" not in json.loads(a)["stats"]

    plan_file = plans[0] / "plan.json"
    sims = _twice(tmp_path, "sim", lambda out: ["simulate", str(plan_file)])
    for name in ("report.json", "cloud.ply", "coverage.png", "deviation.png"):
        a, b = ((s / name).read_bytes() for s in sims)
        assert a == b, name
    assert all((s / "timings.json").is_file() for s in sims)
