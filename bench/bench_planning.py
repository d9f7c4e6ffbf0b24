"""Planning time of the default part at the default budget and at 2x and 4x the sections.

The cost should grow no faster than the number of sections (ratio of time <= ratio of sections).
Times are the least of `--repeat` runs. On one core they are process CPU seconds (the machine
may be shared: wall time would count the other processes, and one slow run would decide a
single measurement); the sampler's share is timed on its own. Spread over the usable cores, as
`twin plan` runs, they are wall seconds, which only an otherwise idle machine shows fairly.

    python -m bench.bench_planning [--repeat 5]
"""

from __future__ import annotations

import argparse

import numpy as np

from twin.parallel import spread_over, usable_cores
from twin.parts.load import load_part
from twin.pipeline.session import default_sampler, plan_part
from twin.registry import default_host

from .timing import least


def measure(sections: int, repeat: int, cores: int) -> dict:
    params = {"sampler": {"sections": sections}} if sections else None
    cpu, _, result = least(lambda: plan_part(params=params), repeat)
    with spread_over(cores):
        _, spread, _ = least(lambda: plan_part(params=params), repeat)
    host = default_host()
    surface = load_part(None)
    sampler = host.create("samplers", default_sampler(host), (params or {}).get("sampler", {}))
    sampler_cpu, _, _ = least(
        lambda: sampler.sample(surface, None, np.random.default_rng(0)), repeat)
    return {"cpu": cpu, "spread": spread, "sampler": sampler_cpu, **result.plan.stats}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.bench_planning")
    parser.add_argument("--repeat", type=int, default=5,
                        help="runs per budget; the least time is kept (default 5)")
    args = parser.parse_args(argv)
    cores = usable_cores()
    base = measure(0, args.repeat, cores)
    n = base["n_sections"]
    rows = [base] + [measure(factor * n, args.repeat, cores) for factor in (2, 4)]
    print(f"default part, default methods; least of {args.repeat} runs; CPU seconds on one "
          f"core, wall seconds spread over {cores} cores as `twin plan` runs")
    print(f"{'sections':>8} {'points':>7} {'viewpoints':>10} {'plan s':>7} {'sampler s':>9} "
          f"{f'{cores} cores s':>11} {'x sections':>10} {'x time':>7} {'x sampler':>9} "
          f"{'x cores':>8}")
    for r in rows:
        print(f"{r['n_sections']:>8} {r['n_points']:>7} {r['n_viewpoints']:>10} "
              f"{r['cpu']:>7.3f} {r['sampler']:>9.3f} {r['spread']:>11.3f} "
              f"{r['n_sections'] / n:>10.1f} {r['cpu'] / base['cpu']:>7.2f} "
              f"{r['sampler'] / base['sampler']:>9.2f} {r['spread'] / base['spread']:>8.2f}")


if __name__ == "__main__":
    main()
