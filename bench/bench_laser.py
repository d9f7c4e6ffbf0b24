"""The laser emulation's speed: each ray caster inside the emulator against the raw library call
on the same rays (their ratio is the emulator's overhead), and the emulation's wall time against
the scan time it simulates.

The scan: two strokes over the default part at 0.05 m/s (like the default plan's, ~27 s of
scanning at 100 profiles/s of 800 points), the laser 0.3 m above the surface looking down. With
`--plan plan.json` the whole `twin simulate` of that plan (robot twin, laser stage, maps and
files) is timed too: warm in this process, and in fresh processes with their imports apart.

    python -m bench.bench_laser [--plan DIR/plan.json] [--repeat N] [--no-pybullet]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from twin.laser.emulate import emulate_detailed
from twin.laser.integrate import PART_BODY, ray_mesh
from twin.laser.raycast import Scene, SceneBody, SceneRayCaster
from twin.laser.scanner_model import ScannerOptics
from twin.parts.load import load_part
from twin.registry import default_host
from twin.scanners import resolve_scanner

from .timing import least

SPEED = 0.05


@dataclass(frozen=True)
class Recording(SceneRayCaster):
    """Passes every call to `inner` and keeps its arguments, so the raw call can replay them."""

    name: ClassVar[str] = "recording"
    inner: Any = None
    calls: list = field(default_factory=list)

    @property
    def thread_safe(self) -> bool:  # type: ignore[override]
        return self.inner.thread_safe

    def build(self, scene: Scene) -> None:
        return None

    def _timed(self, kind, origins, directions, max_distance):
        start = time.perf_counter()
        out = getattr(self.inner, kind)(origins, directions, max_distance)
        # A list, not a tuple: normals asked for later add their time to their call's.
        self.calls.append([kind, origins, directions, max_distance, time.perf_counter() - start])
        return out

    def intersect(self, origins, directions, max_distance):
        return self._timed("intersect", origins, directions, max_distance)

    def first_hits(self, origins, directions, max_distance):
        distance, body, normals = self._timed("first_hits", origins, directions, max_distance)
        call = next(c for c in reversed(self.calls) if c[1] is origins)  # threads append too

        def timed_normals(index):  # the caster's own work, on demand: counted in its time
            start = time.perf_counter()
            out = normals(index)
            call[4] += time.perf_counter() - start
            return out

        return distance, body, timed_normals

    def occluded(self, origins, directions, max_distance):
        return self._timed("occluded", origins, directions, max_distance)


def stroke_frames(surface, rate: float) -> np.ndarray:
    """Laser frames of two opposite strokes along x over the part, 0.3 m above its top."""
    (x0, y0, _), (x1, y1, z1) = surface.bounds
    per = int((x1 - x0) / SPEED * rate)
    frames = []
    for y, sign in ((y0 + 0.3 * (y1 - y0), 1.0), (y0 + 0.7 * (y1 - y0), -1.0)):
        xs = np.linspace(x0, x1, per)[:: int(sign)]
        T = np.tile(np.eye(4), (per, 1, 1))
        # +Y travel along +-x, +Z down, X = Y x Z.
        y_axis, z_axis = np.array([sign, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
        T[:, :3, :3] = np.column_stack([np.cross(y_axis, z_axis), y_axis, z_axis])
        T[:, 0, 3], T[:, 1, 3], T[:, 2, 3] = xs, y, z1 + 0.3 - 0.02
        frames.append(T)
    return np.concatenate(frames)


def raw_seconds(name: str, caster: SceneRayCaster, calls: list) -> float:
    """Time of the library calls alone on the recorded rays (inputs prepared beforehand)."""
    if name == "embree":
        scene = caster.backend.scene
        prepared = [(kind, caster.raw_inputs(o, d, m)) for kind, o, d, m, _ in calls]
        start = time.perf_counter()
        for kind, (o32, d32, far) in prepared:
            if kind in ("intersect", "first_hits"):
                scene.run(o32, d32, dists=far, output=1)
            else:
                scene.run(o32, d32, dists=far, query="OCCLUDED")
        return time.perf_counter() - start
    import pybullet as p  # the benchmark, like twin.sim, may call PyBullet itself

    backend = caster.backend
    batches = [b for _, o, d, m, _ in calls for b in backend.raw_batches(o, d, m)]
    start = time.perf_counter()
    for a, b in batches:
        p.rayTestBatch(a, b, numThreads=caster.threads, physicsClientId=backend.client)
    return time.perf_counter() - start


def bench_caster(name: str, params: dict, scene: Scene, frames: np.ndarray,
                 optics: ScannerOptics, repeat: int) -> None:
    """One row: the emulation's least wall and CPU time of `repeat` runs, its raw calls the
    fastest replay."""
    caster = default_host().create("raycasters", name, params).with_scene(scene)
    caster.cast(frames[:1, :3, 3], np.array([[0.0, 0.0, -1.0]]), 1.0)  # build the BVH
    # One recorded run gives the rays (the same in every run) and the time inside the caster;
    # the emulation is timed without the recording, which keeps every batch's rays alive (a
    # few hundred MB the emulation itself frees batch by batch).
    recording = Recording(inner=caster).with_scene(scene)
    emulate_detailed(frames, optics, recording, np.random.default_rng(0), targets=[PART_BODY])
    cpu, wall, result = least(lambda: emulate_detailed(
        frames, optics, caster, np.random.default_rng(0), targets=[PART_BODY]), repeat)
    rays = sum(len(c[1]) for c in recording.calls)
    in_caster = sum(c[4] for c in recording.calls)
    raw = min(raw_seconds(name, caster, recording.calls) for _ in range(repeat))
    scan_time = len(frames) / optics.spec.profile_rate_hz
    label = f"{name} {','.join(f'{k}={v}' for k, v in params.items())}"
    print(f"{label:<22} {rays / 1e6:7.2f} {raw:8.2f} {rays / raw / 1e6:9.2f} {wall:8.2f} "
          f"{rays / wall / 1e6:9.2f} {raw / wall:7.0%} {in_caster:8.2f} {raw / in_caster:7.0%} "
          f"{scan_time / wall:9.1f}x {cpu:7.2f} {len(result.cloud):>9}")


def bench_simulate(plan_path: str, repeat: int) -> None:
    """The whole `twin simulate` of the plan, maps included, on the cores the command uses
    (every usable one; TWIN_WORKERS caps it): `repeat` runs in this process (the libraries
    loaded and the part's geometry cached, its ray-casting scene and coverage grid built again
    each run), then `repeat` pairs of fresh processes, one running the command and one that only
    imports what the command's own process imports (not what its map painter imports, beside
    it). The pairs' differences are the simulation's share of a fresh run, first-use costs
    (page faults, caches) included. Each run's timings.json also gives the share of the robot
    twin and the laser emulation alone (before coverage, deviation, tracker and maps), and the
    fresh runs' CPU seconds (all their threads and children) show how much of two cores the
    command keeps busy."""
    import shutil
    import tempfile

    from twin.cli import main as twin_main
    from twin.parallel import command_workers

    out = tempfile.mkdtemp(prefix="bench-laser-sim-")
    args = ["simulate", plan_path, "--out", out]

    def twin_and_laser() -> float:
        t = json.loads(Path(out, "timings.json").read_text())
        return t["simulate_s"] - t["laser_evaluation_s"] - t["laser_maps_s"]

    try:
        with contextlib.redirect_stdout(io.StringIO()):
            twin_main(args)  # the imports and the first world, not counted
            warm, warm_share = [], []
            for _ in range(repeat):
                warm.append(_timed(lambda: twin_main(args)))
                warm_share.append(twin_and_laser())
        timings = json.loads(Path(out, "timings.json").read_text())
        cycle = json.loads(Path(out, "report.json").read_text())["cycle_time_s"]
        modules = _modules_of_a_run(args)
        command = f"from twin.cli import main; main({args!r})"
        only_imports = (f"import importlib\nfor m in {modules!r}:\n"
                        "    try: importlib.import_module(m)\n    except Exception: pass")
        fresh, imports, fresh_share, cpu = [], [], [], []
        for _ in range(repeat):  # interleaved: a machine's drift touches both alike
            before = _children_cpu()
            fresh.append(_timed(lambda: _python(command)))
            cpu.append(_children_cpu() - before)
            fresh_share.append(twin_and_laser())
            imports.append(_timed(lambda: _python(only_imports)))
    finally:
        shutil.rmtree(out, ignore_errors=True)

    def show(label: str, walls: list[float], against_cycle: bool = True) -> str:
        best, mid = min(walls), float(np.median(walls))
        if not against_cycle:
            return f"{label:<34} least {best:5.2f} s, median {mid:5.2f} s"
        return (f"{label:<34} least {best:5.2f} s ({cycle / best:5.1f}x real time), "
                f"median {mid:5.2f} s ({cycle / mid:5.1f}x)")

    work = [a - b for a, b in zip(fresh, imports, strict=True)]
    print(f"\nsimulate {plan_path}, a {cycle:.2f} s cycle, on {command_workers()} cores, "
          f"{repeat} runs each:")
    print(show("warm, in this process", warm))
    print(show("  of which robot twin + emulation", warm_share))
    print(show("fresh process, the command", fresh))
    print(show("  of which robot twin + emulation", fresh_share))
    print(show("fresh process, its CPU seconds", cpu, against_cycle=False))
    print(show("fresh process, its imports only", imports, against_cycle=False))
    print(show("fresh process minus its imports", work))
    print(f"last warm run: laser setup {timings['laser_setup_s']:.2f} s, emulation "
          f"{timings['laser_emulation_s']:.2f} s for {timings['laser_scan_time_s']:.2f} s of "
          f"scanning ({1 / timings['laser_emulation_over_scan_time']:.1f}x), evaluation "
          f"{timings['laser_evaluation_s']:.2f} s, then waiting for the maps "
          f"{timings['laser_maps_s']:.2f} s")


def _children_cpu() -> float:
    """CPU seconds of every child this process has waited for (and theirs), so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _timed(fn: Callable[[], Any]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def _python(code: str) -> str:
    """Run `code` in a fresh interpreter of this one; its standard output."""
    return subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                          text=True).stdout


def _modules_of_a_run(args: list[str]) -> list[str]:
    """The modules a fresh `twin` process has imported once `args` have run, in order."""
    code = ("import contextlib, io, json, sys\nfrom twin.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    main({args!r})\nprint(json.dumps(list(sys.modules)))")
    return json.loads(_python(code))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", help="also time twin simulate (with the laser) on this plan")
    parser.add_argument("--repeat", type=int, default=1,
                        help="the fastest of this many runs of each (a shared machine's load "
                             "only ever slows a run down)")
    parser.add_argument("--no-pybullet", action="store_true",
                        help="skip the pybullet caster (ten seconds a run)")
    args = parser.parse_args()
    surface = load_part(None)
    spec = resolve_scanner(default_host())
    optics = ScannerOptics.from_spec(spec)
    scene = Scene.of([SceneBody.from_mesh(PART_BODY, ray_mesh(surface), "part")])
    frames = stroke_frames(surface, spec.profile_rate_hz)
    print(f"part {surface.name}: {len(scene.bodies[0].faces)} triangles; scanner {spec.name}: "
          f"{len(frames)} profiles x {spec.points_per_profile} points "
          f"({len(frames) / spec.profile_rate_hz:.1f} s of scanning)")
    print(f"{'caster':<22} {'Mrays':>7} {'raw s':>8} {'raw Mr/s':>9} {'emu s':>8} "
          f"{'emu Mr/s':>9} {'raw/emu':>7} {'caster s':>8} {'raw/cst':>7} {'realtime':>10} "
          f"{'cpu s':>7} {'points':>9}")
    print("(raw: the library call alone on the recorded rays; emu: the whole emulation; "
          "caster: time inside the caster's calls during a recorded run of it (summed over "
          "threads); realtime: "
          "scan time / emulation wall time; cpu: the emulation's CPU time, all threads)")
    rows = [("embree", {"threads": 1}), ("embree", {"threads": 2})]
    for name, params in rows + ([] if args.no_pybullet else [("pybullet", {"threads": 0})]):
        bench_caster(name, params, scene, frames, optics, args.repeat)
    if args.plan:
        bench_simulate(args.plan, args.repeat)
    print(f"load average: {', '.join(f'{x:.1f}' for x in os.getloadavg())} on "
          f"{os.cpu_count()} cores")


if __name__ == "__main__":
    main()
