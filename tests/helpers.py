"""Helpers shared by the test suite (importable as `helpers`: tests/ is on pytest's path)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TWIN = [sys.executable, "-m", "twin.cli"]


def turntable_cell(pose: str, travel_deg: tuple[float, float] = (-180, 180), *,
                   robot: str = "irb1200-5-90", external_axis: int | None = None,
                   extra: str = "") -> str:
    """A cell file's text: `robot` and a turntable carrying the part, its axis at `pose`
    (x,y,z mm, rx,ry,rz deg), turning `travel_deg` at 90 deg/s and 180 deg/s^2; `extra` (TOML
    tables: obstacles) after it."""
    return (f'[robot]\nname = "{robot}"\n\n[[axis]]\nname = "turntable"\ntype = "rotary"\n'
            f'carries = "part"\npose = "{pose}"\ntravel_deg = [{travel_deg[0]}, '
            f'{travel_deg[1]}]\nspeed_deg_s = 90\nacceleration_deg_s2 = 180\n'
            + (f"external_axis = {external_axis}\n" if external_axis is not None else "")
            + extra)


def track_axis(travel_mm: tuple[float, float], *, name: str | None = None,
               jerk_mm_s3: float | None = None) -> str:
    """A cell file's [[axis]] table: a linear track carrying the robot along the cell's +Y,
    travelling `travel_mm` at 1000 mm/s and 2000 mm/s^2 (the jerk the file's default unless
    given)."""
    return ("\n[[axis]]\n" + (f'name = "{name}"\n' if name else "")
            + f'type = "linear"\npose = "0,0,0,0,0,90"\ntravel_mm = [{travel_mm[0]}, '
            f"{travel_mm[1]}]\nspeed_mm_s = 1000\nacceleration_mm_s2 = 2000\n"
            + (f"jerk_mm_s3 = {jerk_mm_s3}\n" if jerk_mm_s3 is not None else ""))


def run_twin(*args: str, env: dict[str, str] | None = None,
             cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """Run the real command line in a subprocess, as a user would."""
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([*TWIN, *args], capture_output=True, text=True, env=full_env,
                          cwd=cwd, timeout=600)


def twin_main(*args: str, env: dict[str, str] | None = None,
              cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """`twin *args` through twin.cli.main (the console script's own entry point) in this
    process, as run_twin gives it: exit code, stdout and stderr. For a test about what a
    command does, not about its process: it saves the 2-3 s of imports a new process pays.

    Captured at the file descriptors, so forked workers' writes and json_stdout's swap of
    stdout are seen as in a process of its own; `env` is set and `cwd` entered for the run
    only. Not for what only a process shows: the entry point, imports at start-up, signals,
    plugins found through a changed environment (the registry is loaded once per process)."""
    import io
    import signal
    import tempfile
    import threading

    from twin.cli import main

    saved_env = {k: os.environ.get(k) for k in env or {}}
    saved_sigint = signal.getsignal(signal.SIGINT)
    saved_cwd = os.getcwd()
    saved_streams = sys.stdout, sys.stderr
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        sys.stdout.flush()
        sys.stderr.flush()
        saved_fds = os.dup(1), os.dup(2)
        try:
            os.environ.update(env or {})
            if cwd is not None:
                os.chdir(cwd)
            os.dup2(out.fileno(), 1)
            os.dup2(err.fileno(), 2)
            # Unbuffered: nothing left in a buffer for a forked child to write twice.
            sys.stdout, sys.stderr = (
                io.TextIOWrapper(io.FileIO(fd, "w", closefd=False), encoding="utf-8",
                                 write_through=True) for fd in (1, 2))
            try:
                code = main(list(args))
            except SystemExit as exc:  # argparse's refusals
                code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
        finally:
            sys.stdout, sys.stderr = saved_streams
            for fd, saved in zip((1, 2), saved_fds, strict=True):
                os.dup2(saved, fd)
                os.close(saved)
            os.chdir(saved_cwd)
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, saved_sigint)  # as a process's end leaves it
            for k, v in saved_env.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        texts = []
        for f in (out, err):
            f.seek(0)
            texts.append(f.read().decode("utf-8", errors="replace").replace("\r\n", "\n"))
    return subprocess.CompletedProcess(["twin", *args], code, *texts)


# The laser frame looking down (+Z down), travelling along the part's +X (+Y along +X).
DOWN_WXYZ = (0.0, 0.5 ** 0.5, 0.5 ** 0.5, 0.0)


def two_stroke_plan(xs: tuple[float, float, float] = (-0.1, 0.0, 0.1),
                    ys: tuple[float, float] = (-0.05, 0.05), top: float = 0.06):
    """Three planes x = xs across the default part, two viewpoints (at ys) each, 0.30 m above
    its top `top`, pointing down: a stroke out at 50 mm/s, a transit, a stroke back at 80 mm/s.
    A twin.model.Plan small enough to fly in a test."""
    from twin.model import MethodChoice, PartInfo, Plan, ScannerSpec, Section, Segment, Viewpoint

    sections = tuple(Section(origin=[x, 0, top], normal=[1, 0, 0],
                             points=[[x, y, top] for y in ys], normals=[[0, 0, 1]] * 2)
                     for x in xs)
    viewpoints = tuple(Viewpoint(section=k, position=[x, y, top + 0.30],
                                 quaternion_wxyz=DOWN_WXYZ, covers=(j,))
                       for k, x in enumerate(xs) for j, y in enumerate(ys))
    path = (Segment("scan", (0, 2, 4), 0.05), Segment("transit", (4, 5)),
            Segment("scan", (5, 3, 1), 0.08))
    return Plan(part=PartInfo("freeform-500x250", "builtin", "m",
                              ((-0.25, -0.125, 0.02), (0.25, 0.125, 0.06))),
                scanner=ScannerSpec("metrascan-3d-r", 0.175, 0.425, 49.2, 60.0),
                methods={"sampler": MethodChoice("test")}, sections=sections,
                viewpoints=viewpoints, path=path)


def shared_folder(tmp_path_factory, name: str, make) -> Path:
    """A folder `make(folder)` fills once per test run, however many xdist workers ask for it.

    A session fixture is per worker process: `twin plan` on the default part, a small matrix
    run, would run once on each worker. The first worker to ask makes the folder under the
    run's own temporary root (shared by its workers) holding a lock; the others wait for the
    lock and find it done. A `make` that raises leaves no folder: the next to ask tries again
    (and fails the same way, in its own tests)."""
    import fcntl
    import shutil

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the run's root; each worker's basetemp is a child of it
    folder, done = root / f"shared-{name}", root / f"shared-{name}.done"
    with open(root / f"shared-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            make(folder)
            done.touch()
    return folder


def shared_run(tmp_path_factory, name: str, args_of, env: dict[str, str] | None = None
               ) -> tuple[subprocess.CompletedProcess[str], Path]:
    """`twin *args_of(OUT)` run once per test run (shared_folder): what it returned, and OUT.
    In this process (twin_main); with an `env`, in a process of its own (run_twin), which is
    where a changed environment reaches the plugin registry."""
    import json

    def make(folder: Path) -> None:
        args = args_of(folder / "out")
        result = twin_main(*args) if env is None else run_twin(*args, env=env)
        (folder / "result.json").write_text(json.dumps(
            [result.args, result.returncode, result.stdout, result.stderr]))

    folder = shared_folder(tmp_path_factory, name, make)
    result = subprocess.CompletedProcess(*json.loads((folder / "result.json").read_text()))
    return result, folder / "out"
