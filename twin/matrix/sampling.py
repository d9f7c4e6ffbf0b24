"""One sampling per part and sampler in a matrix run, shared by the rows that plan from it.

Every planner and path of a sampler plans from the same sections, so the first row to need them
samples and keeps them in DIR/.sections/ (an npz file per sampling, written atomically); the
others, in any worker process, read them instead of sampling again (the error-driven sampler
takes ~3 CPU s a row on the default part at the demo's budget).

A sampler's sections depend only on what it is given: the part's geometry as it reaches the
sampler (planning frame, scanned faces), the sampler with its parameters and the hash of its
code, the scanner, the random generator's state, the tool's version and its sources. The file's
name is a hash of them, so a change to any samples again, and the sections read back are the
ones the sampler gave (the same doubles: the plans are the same byte for byte). A file that
cannot be read back whole is sampled again. The rows' planning time counts the sampler's time
as it was measured where it sampled.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import io
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..fileio import atomic_write_bytes
from ..model import Section
from ..registry import PluginHost
from .combos import code_hash

FOLDER = ".sections"


@functools.cache
def _twin_source() -> str:
    """sha256 over the twin package's sources: a part's sections are cut by its code (the
    version string does not change with it), so a DIR kept across an upgrade samples again."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).resolve().parents[1].rglob("*.py")):
        h.update(path.read_bytes())
    return h.hexdigest()


def sampling_key(sampler: Any, surface: Any, scanner: Any, rng: np.random.Generator) -> str:
    """sha256 over every input that decides a sampler's sections (module doc)."""
    data = {"sampler": sampler.name, "params": sampler.params(),
            "code": code_hash(type(sampler)), "surface": surface.sha256,
            "faces": getattr(surface, "faces", None),
            "scanner": None if scanner is None else scanner.to_dict(),
            "rng": rng.bit_generator.state, "version": __version__, "twin": _twin_source()}
    text = json.dumps(data, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _pack(sections: tuple[Section, ...], seconds: float, state: dict[str, Any]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, origins=np.array([s.origin for s in sections]),
             normals=np.array([s.normal for s in sections]),
             counts=np.array([len(s.points) for s in sections]),
             points=np.concatenate([s.points for s in sections]),
             point_normals=np.concatenate([s.normals for s in sections]),
             seconds=np.array(seconds), state=np.array(json.dumps(state)))
    return buf.getvalue()


def _unpack(path: Path) -> tuple[tuple[Section, ...], float, dict[str, Any]] | None:
    """The sections, sampling time and generator state kept in `path`; None (and the file
    removed) if it cannot be read back whole."""
    try:
        with np.load(path, allow_pickle=False) as data:
            cuts = np.cumsum(data["counts"])[:-1]
            sections = tuple(
                Section(origin=o, normal=n, points=p, normals=pn)
                for o, n, p, pn in zip(data["origins"], data["normals"],
                                       np.split(data["points"], cuts),
                                       np.split(data["point_normals"], cuts), strict=True))
            return sections, float(data["seconds"]), json.loads(str(data["state"]))
    except Exception:  # a truncated zip, an empty file, sections off their planes: sampled
        path.unlink(missing_ok=True)  # again and kept anew, not failed on every rerun
        return None


def samplers_first(combos: Sequence[Any]) -> list[Any]:
    """The combinations in the order to start them: the first of each part's sampler first,
    the others after in their order, so that no two workers sample the same sections at once
    (and, the rows being in registry order, the paper's per-point-cone baseline, the longest,
    starts early)."""
    firsts = {(c.part_label, c.sampler): i for i, c in reversed(list(enumerate(combos)))}
    lead = set(firsts.values())
    return ([combos[i] for i in sorted(lead)]
            + [c for i, c in enumerate(combos) if i not in lead])


@dataclass
class SharedSampling:
    """The sampling of one matrix row: sections kept in (and read from) `folder`.

    seconds : the sampler's own time over this row's samplings, s (measured here, or where the
        sections were sampled).
    """

    folder: Path
    seconds: float = 0.0

    def host(self, host: PluginHost) -> PluginHost:
        """`host`, whose samplers keep and share their sections here."""
        return _Host(entries=host.entries, broken=host.broken, shared=self)

    def sampler(self, sampler: Any) -> Any:
        """A copy of `sampler` whose `sample` shares its sections (the pipeline's checks apply
        as ever: watched here, check_sections by the pipeline)."""
        from ..pipeline.checks import watched

        def sample(surface: Any, scanner: Any, rng: np.random.Generator
                   ) -> tuple[Section, ...]:
            path = self.folder / f"{sampling_key(sampler, surface, scanner, rng)}.npz"
            kept = _unpack(path) if path.is_file() else None
            if kept is not None:
                sections, seconds, state = kept
                rng.bit_generator.state = state  # as the sampler left it
            else:
                start = time.perf_counter()
                sections = watched(sampler).sample(surface, scanner, rng)
                seconds = time.perf_counter() - start
                if isinstance(sections, tuple) and sections \
                        and all(isinstance(s, Section) for s in sections):
                    self.folder.mkdir(parents=True, exist_ok=True)
                    atomic_write_bytes(path, _pack(sections, seconds, rng.bit_generator.state))
            self.seconds += seconds
            return sections

        clone = copy.copy(sampler)
        # An instance attribute shadows the method for the copy only (as checks.watched does).
        object.__setattr__(clone, "sample", sample)
        return clone


@dataclass
class _Host(PluginHost):
    shared: SharedSampling | None = None

    def create(self, kind: str, name: str, params: dict[str, Any] | None = None) -> Any:
        component = super().create(kind, name, params)
        return component if kind != "samplers" or self.shared is None \
            else self.shared.sampler(component)
