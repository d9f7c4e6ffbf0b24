"""The combinations of a matrix run: part x cell x sampler x planner x path, each with a content
key.

Cells (`--cells`): each a cell file (its robot, axes, obstacles; a turntable's is flown in
set-ups of its angles), `setups` (the part in set-ups without axes, in the --cell file's cell or
the default one) or `default` (the --cell file's or the default cell, one seat pose), so that a
large part's track, turntable and set-ups compare in one table.

Every sampler of a part runs at one budget, sections x points per section, so that the methods
are compared at equal numbers of samples (as the paper's Table 1): `--budget SxP`, else the
`--set sampler.sections/points` given, else the default sampler's own count on that part (its
sections, and its points per section rounded from their mean). `--budget native` lets each
sampler choose its own count (the paper ran its GD baseline so).

The key is a sha256 over everything that decides a combination's result: the part's geometry,
the components with their effective parameters and the hash of the code that defines them, the
scanner spec, the robot and part pose, the `--set` values, the seed, the laser options and the
tool's version. A finished combination whose key still matches is
skipped on a rerun; any change to those inputs reruns it.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from .. import __version__
from ..errors import InputError
from ..registry import PluginHost, default_host

STAGE_KINDS = {"sampler": "samplers", "planner": "planners", "path": "paths"}
NATIVE = "native"
BUDGET_KEYS = ("sections", "points")


def _default_laser() -> Any:
    from ..laser.integrate import LaserOptions

    return LaserOptions()


@dataclass(frozen=True)
class Settings:
    """What every combination of one run shares (plain data: it crosses process boundaries).

    params : stage -> {key: value} from `--set STAGE.KEY=VALUE`, given to every component of
        the stage; component_params : component name -> {key: value} from `--set NAME.KEY=VALUE`.
    laser : twin.laser.integrate.LaserOptions; None: no laser stage (--no-laser).
    budget : "SxP", "native", or None for the default (see the module's docstring).
    seeds : noise seeds each combination is flown with: the laser's seed and the next ones.
    cell : a cell file's twin.robot.cell_file.CellSpec (--cell), or None.
    robots : the robots read from files in this process (twin.robot.robots.file_robots): the
        workers, which load only the installed plugins, register them (adopt_robots).
    """

    unit: str = "mm"
    faces: str = "up"
    scanner: str | None = None
    scanner_file: str | None = None
    robot: str | None = None
    part_pose: str | None = None
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    component_params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    seed: int = 0
    laser: Any = field(default_factory=_default_laser)
    budget: str | None = None
    seeds: int = 1
    cell: Any = None
    robots: tuple[Any, ...] = ()

    def params_for(self, stage: str, name: str) -> dict[str, Any]:
        return {**self.params.get(stage, {}), **self.component_params.get(name, {})}


SETUPS = "setups"
DEFAULT_CELL = "default"


@dataclass(frozen=True)
class Layout:
    """How a row places the part: `label` (the cells column), the cell file's spec (None: the
    default cell) and whether it is flown in set-ups (a turntable's angles, or seat poses)."""

    label: str
    spec: Any = None
    setups: bool = False

    def key(self) -> dict[str, Any]:
        return {"label": self.label, "setups": self.setups,
                "spec": None if self.spec is None else self.spec.to_dict()}


def parse_cells(items: Sequence[str] | None, base: Any = None) -> list[Layout]:
    """--cells: cell files, `setups` or `default` -> their Layouts (module doc); `base`: the
    --cell file's spec (the cell of `setups` and `default`). None: one row per combination in
    the --cell (or default) cell, as without the option."""
    from ..place.auto import has_turntable
    from ..robot.cell_file import read_cell

    base_label = Path(base.source).stem if base is not None else DEFAULT_CELL
    if not items:
        return [Layout(base_label, base, has_turntable(base))]
    layouts = []
    for item in items:
        word = item.strip()
        if word.lower() == SETUPS:
            if has_turntable(base):
                raise InputError(f"--cells setups: the --cell file {base.source} has a "
                                 "turntable, whose set-ups are its angles: give it in --cells "
                                 "instead", stage="matrix")
            layouts.append(Layout(SETUPS, base, True))
        elif word.lower() == DEFAULT_CELL:
            layouts.append(Layout(base_label, base, has_turntable(base)))
        else:
            spec = read_cell(word)
            layouts.append(Layout(Path(word).stem, spec, has_turntable(spec)))
    labels = [layout.label for layout in layouts]
    if len(set(labels)) < len(labels):
        raise InputError(f"--cells: two cells share a name ({', '.join(labels)}): give each "
                         "once, or rename a file", stage="matrix")
    return layouts


@dataclass(frozen=True)
class Combo:
    """One cell of the matrix: which part (as the user named it) and which components."""

    part: str | None
    part_label: str
    sampler: str
    planner: str
    path: str
    settings: Settings
    key: str
    # (sections, points per section) every sampler of the part must return; None: native.
    budget: tuple[int, int] | None = None
    layout: Layout = field(default_factory=lambda: Layout(DEFAULT_CELL))
    # Whether the run compares cells (--cells): the cell is then a level of its folder.
    cells: bool = False

    @property
    def methods(self) -> dict[str, str]:
        return {"sampler": self.sampler, "planner": self.planner, "path": self.path}

    @property
    def params(self) -> dict[str, dict[str, Any]]:
        return {stage: with_budget(stage, self.settings.params_for(stage, name), self.budget)
                for stage, name in self.methods.items()}

    @property
    def budget_label(self) -> str:
        return budget_label(self.budget)

    @property
    def folder(self) -> PurePosixPath:
        """Where its artefacts go, relative to the run's output folder."""
        cell = (safe_name(self.layout.label),) if self.cells else ()
        return PurePosixPath(safe_name(self.part_label), *cell,
                             "__".join(safe_name(n) for n in self.methods.values()))

    @property
    def names(self) -> tuple[str, ...]:
        """What tells it from the other combinations of its part: its methods (and its cell
        where the run compares cells)."""
        return (*self.methods.values(), *((self.layout.label,) if self.cells else ()))

    @property
    def ident(self) -> dict[str, str]:
        return {"part": self.part_label, "cell": self.layout.label, **self.methods,
                "budget": self.budget_label}


def with_budget(stage: str, params: dict[str, Any],
                budget: tuple[int, int] | None) -> dict[str, Any]:
    """A stage's parameters with the budget set on the sampler."""
    if stage != "sampler" or budget is None:
        return params
    return {**params, **dict(zip(BUDGET_KEYS, budget, strict=True))}


def budget_label(budget: tuple[int, int] | None) -> str:
    return NATIVE if budget is None else f"{budget[0]}x{budget[1]}"


def parse_budget(text: str | None) -> tuple[int, int] | str | None:
    """--budget: None (the default), "native", or "SxP" -> (S, P), checked as a sampler checks
    its own budget."""
    if text is None or text.strip() == NATIVE:
        return None if text is None else NATIVE
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise InputError(f"--budget takes SECTIONSxPOINTS (e.g. 11x41) or 'native', got {text!r}",
                         stage="matrix")
    budget = int(match[1]), int(match[2])
    from ..components import MAX_BUDGET

    if not (1 <= budget[0] <= MAX_BUDGET and 2 <= budget[1] <= MAX_BUDGET):
        raise InputError(f"--budget {text}: need 1..{MAX_BUDGET} sections and 2..{MAX_BUDGET} "
                         "points per section", stage="matrix")
    return budget


def safe_name(name: str) -> str:
    """A file-name-safe form of a part or component name."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "unnamed"


def choose(kind: str, choice: str | None, host: PluginHost) -> list[str]:
    """'all' (or None) -> every registered name of `kind`; 'a,b' -> those, checked."""
    if choice is None or choice.strip() == "all":
        names = host.names(kind)
        if not names:
            raise InputError(f"no {kind} are registered (see 'twin plugins')", stage="matrix")
        return names
    names = [n.strip() for n in choice.split(",") if n.strip()]
    if not names:
        raise InputError(f"--{kind}: expected 'all' or a comma list of names", stage="matrix")
    for name in names:
        host.get(kind, name)  # raises InputError naming the known ones
    return list(dict.fromkeys(names))


def split_sets(items: Sequence[str], host: PluginHost) -> tuple[dict, dict]:
    """--set items -> (stage params, component params); 'adaptive.p=0.3' targets one component."""
    from ..cli.options import parse_sets

    names = sorted({n for kind in STAGE_KINDS.values() for n in host.names(kind)})
    parsed = parse_sets(items, (*STAGE_KINDS, *names))
    stage = {s: parsed[s] for s in STAGE_KINDS if parsed[s]}
    component = {n: parsed[n] for n in names if parsed[n]}
    return stage, component


def code_hash(cls: type) -> str:
    try:
        return hashlib.sha256(Path(inspect.getfile(cls)).read_bytes()).hexdigest()
    except (OSError, TypeError):  # defined interactively: fall back on its qualified name
        return f"{cls.__module__}.{cls.__qualname__}"


def _component_key(host: PluginHost, stage: str, name: str, settings: Settings,
                   budget: tuple[int, int] | None = None) -> dict[str, Any]:
    kind = STAGE_KINDS[stage]
    # Creating it here checks every --set value against every chosen component before any work.
    component = host.create(kind, name, with_budget(stage, settings.params_for(stage, name),
                                                    budget))
    return {"name": name, "params": component.params(),
            "code": code_hash(host.get(kind, name).item)}


def content_key(surface_sha256: str, components: Mapping[str, Mapping[str, Any]],
                scanner: Mapping[str, Any], settings: Settings,
                layout: Layout | None = None) -> str:
    """sha256 over every input that decides a combination's result.

    The `--set` values and the budget enter through the components' effective parameters, so
    setting a parameter to its default is the same computation and keeps the key.
    """
    data = {"part": surface_sha256, "faces": settings.faces, "components": components,
            "scanner": scanner, "robot": settings.robot, "part_pose": settings.part_pose,
            "seed": settings.seed, "seeds": settings.seeds, "laser": repr(settings.laser),
            "version": __version__,
            "cell": (layout or Layout(DEFAULT_CELL, settings.cell)).key()}
    if settings.robots:  # a file's robot: its figures, not only its name
        from ..robot.robots import fingerprint

        data["robot_files"] = sorted(fingerprint(r) for r in settings.robots)
    text = json.dumps(data, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def part_labels(parts: Sequence[str | None], names: Sequence[str],
                hashes: Sequence[str]) -> list[str]:
    """The parts' names, made unique with a short hash where two different parts share one."""
    labels = []
    for name, sha in zip(names, hashes, strict=True):
        clash = len({h for n, h in zip(names, hashes, strict=True) if n == name}) > 1
        labels.append(f"{name}-{sha[:8]}" if clash else name)
    return labels


# (sampler, part, parameters, scanner, seed) -> own count: each matrix built in a process
# (a test's, a library caller's) samples a part once for its default budget.
_OWN_COUNTS: dict[str, tuple[int, int]] = {}


def _own_count(host: PluginHost, name: str, surface: Any, scanner: Any,
               settings: Settings) -> tuple[int, int]:
    """(sections, mean points per section rounded) of sampler `name` choosing its own count."""
    import numpy as np

    from .isolate import isolated

    params = {k: v for k, v in settings.params_for("sampler", name).items()
              if k not in BUDGET_KEYS}
    key = json.dumps([name, surface.sha256, settings.faces, params, scanner.to_dict(),
                      settings.seed], sort_keys=True, default=str)
    if key in _OWN_COUNTS:
        return _OWN_COUNTS[key]
    sampler = host.create("samplers", name, params)
    try:
        sections = isolated(lambda: sampler.sample(surface, scanner,
                                                   np.random.default_rng(settings.seed)))
    except Exception as exc:
        raise InputError(f"cannot take the default budget from sampler '{name}' on "
                         f"{surface.name} ({type(exc).__name__}: {exc}); give --budget SxP",
                         stage="matrix") from None
    points = sum(len(sec.points) for sec in sections)
    _OWN_COUNTS[key] = len(sections), max(2, round(points / max(len(sections), 1)))
    return _OWN_COUNTS[key]


def part_budget(host: PluginHost, samplers: Sequence[str], surface: Any, scanner: Any,
                settings: Settings) -> tuple[int, int] | None:
    """The budget of every sampler on `surface` (see the module's docstring); None: native."""
    from ..pipeline.session import default_sampler

    asked = parse_budget(settings.budget)
    if asked == NATIVE:
        return None
    own_sets = [n for n in samplers
                if any(k in settings.component_params.get(n, {}) for k in BUDGET_KEYS)]
    if own_sets and len(samplers) > 1:
        raise InputError(f"--set {own_sets[0]}.sections/points would give one sampler another "
                         "count than the others; use --budget SxP for all, or --budget "
                         "native to let each choose", stage="matrix")
    # One sampler alone: its own --set values are the budget as a stage's are.
    given = {**settings.params.get("sampler", {}),
             **{k: v for n in own_sets for k, v in settings.component_params[n].items()
                if k in BUDGET_KEYS}}
    if asked is not None:
        if any(k in given for k in BUDGET_KEYS):
            raise InputError("give the budget once: --budget or --set sampler.sections/points, "
                             "not both", stage="matrix")
        return asked
    own = (None if all(k in given for k in BUDGET_KEYS)
           else _own_count(host, default_sampler(host), surface, scanner, settings))
    sections, points = (given.get(k, own[i] if own else None) for i, k in enumerate(BUDGET_KEYS))
    budget = parse_budget(f"{sections}x{points}")
    assert isinstance(budget, tuple)
    return budget


def build_combos(parts: Sequence[str | None], samplers: str | None, planners: str | None,
                 paths: str | None, settings: Settings,
                 host: PluginHost | None = None,
                 cells: Sequence[str] | None = None) -> list[Combo]:
    """Every combination, parts in the order given, then the `cells` (--cells, parse_cells),
    components in registry (or given) order."""
    from ..parts.load import load_part
    from ..scanners import resolve_scanner

    host = host or default_host()
    layouts = parse_cells(cells, settings.cell)
    if any(layout.setups for layout in layouts):
        if settings.seeds > 1:
            raise InputError("--seeds N with set-ups (--cells setups, a turntable cell) is not "
                             "supported: their clouds are merged from one seed", stage="matrix")
        if settings.part_pose is not None and settings.part_pose.strip().lower() != "auto":
            raise InputError("--part-pose with set-ups (--cells setups, a turntable cell): "
                             "set-ups place the part themselves; give --part-pose auto or "
                             "none", stage="matrix")
    chosen = {"sampler": choose("samplers", samplers, host),
              "planner": choose("planners", planners, host),
              "path": choose("paths", paths, host)}
    # Every stage's --set values checked before a part is loaded or a budget counted.
    keys = {stage: {n: _component_key(host, stage, n, settings) for n in names}
            for stage, names in chosen.items()}
    spec = resolve_scanner(host, settings.scanner, settings.scanner_file)
    scanner = spec.to_dict()
    parts = list(dict.fromkeys(parts or [None]))
    surfaces = [load_part(p, unit=settings.unit, faces=settings.faces) for p in parts]
    hashes = [s.sha256 for s in surfaces]
    labels = part_labels(parts, [s.name for s in surfaces], hashes)
    combos = []
    for part, label, sha, surface in zip(parts, labels, hashes, surfaces, strict=True):
        budget = part_budget(host, chosen["sampler"], surface, spec, settings)
        sampler_keys = {n: _component_key(host, "sampler", n, settings, budget)
                        for n in chosen["sampler"]}
        for layout in layouts:
            for s in chosen["sampler"]:
                for p in chosen["planner"]:
                    for q in chosen["path"]:
                        comps = {"sampler": sampler_keys[s], "planner": keys["planner"][p],
                                 "path": keys["path"][q]}
                        combos.append(Combo(part, label, s, p, q, settings,
                                            content_key(sha, comps, scanner, settings, layout),
                                            budget, layout, cells is not None))
    return combos
