"""One entry point from a `--part` argument to a Surface."""

from __future__ import annotations

import os
import re
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InputError
from ..fileio import input_file
from ..model import PartInfo

if TYPE_CHECKING:
    import numpy as np

    from .surface import Surface

MESH_SUFFIXES = (".stl", ".obj", ".ply")
CAD_SUFFIXES = (".step", ".stp", ".iges", ".igs")
UNITS = ("mm", "m")
FACE_MODES = ("up", "all")


@dataclass(frozen=True)
class PartLimits:
    """The largest part file read, bytes, and the most triangles a mesh part may have: checked
    before the file is parsed (a 2 GB sparse PLY took 17 GB of memory before its refusal), the
    triangle count from the header where the format has one (binary STL, PLY).

    A valid 5 M-triangle STL took 4.2 GB and 168 s to plan (issue 19); 1 M triangles as ASCII
    STL are ~250 MB.
    """

    max_bytes: int = 512 * 2**20
    max_faces: int = 1_000_000


_LIMITS: ContextVar[PartLimits | None] = ContextVar("twin_part_limits", default=None)


def part_limits() -> PartLimits:
    """The limits in force (set by a command's --max-part-mb and --max-faces)."""
    return _LIMITS.get() or PartLimits()


def set_part_limits(limits: PartLimits) -> None:
    """Set the limits for the rest of the current context (a command runs in its own)."""
    _LIMITS.set(limits)


def check_part_file(path: Path) -> None:
    """Refuse a part file that is missing, unreachable, not a regular file or over the size
    limit, before any library opens it."""
    input_file(path, "part file", "part", part_limits().max_bytes,
               remedy="; if it is meant, raise the limit with --max-part-mb")


def load_part(spec: str | None = None, unit: str = "mm", faces: str = "up",
              up: np.ndarray | None = None) -> Surface:
    """The part named by `spec`: None (the default built-in), a built-in name, a mesh file or a
    STEP/IGES file.

    unit : for mesh files only (built-in parts are in metres, STEP/IGES carry their unit).
    faces : for files: "up" or "all"; STEP/IGES also take face indices such as "0,3,5", as
        `twin parts --inspect FILE` lists them.
    up : (3,) for mesh files, the scanning side's direction (default +Z), as a plan made in a
        levelled frame records it.
    """
    if unit not in UNITS:
        raise InputError(f"unit must be one of {', '.join(UNITS)}, got {unit!r}", stage="part")
    if faces not in FACE_MODES and not re.fullmatch(r"\s*\d+\s*(,\s*\d+\s*)*", faces):
        raise InputError(f"faces must be one of {', '.join(FACE_MODES)} or face indices such "
                         f"as 0,3,5 (STEP/IGES), got {faces!r}", stage="part")
    # here, not at load: the built-in parts import scipy.spatial, and the command line's
    # parser reads this module's limits
    from .builtin import DEFAULT_PART, builtin_names, load_builtin

    if spec is None:
        return load_builtin(DEFAULT_PART)
    if spec in builtin_names():
        return load_builtin(spec)
    # Resolved: the plan records the part's source, and a path relative to the folder 'twin plan'
    # ran in would be lost to a 'twin simulate' run anywhere else. realpath, not resolve(): a
    # symlink loop is refused below as a file that cannot be read, not raised as RuntimeError.
    path = Path(os.path.realpath(spec))
    suffix = path.suffix.lower()
    if suffix in CAD_SUFFIXES or suffix in MESH_SUFFIXES:
        check_part_file(Path(spec))
    if suffix in CAD_SUFFIXES:
        from .cad import CadSurface

        return CadSurface.from_file(path, faces=faces)
    if faces not in FACE_MODES:
        raise InputError(f"faces must be one of {', '.join(FACE_MODES)} for a mesh, got "
                         f"{faces!r} (face indices are for STEP/IGES files)", stage="part")
    if suffix not in MESH_SUFFIXES:
        if not suffix:
            return load_builtin(spec)  # reports the known built-in names
        raise InputError(f"{path.name}: unknown part format '{suffix}'; use a built-in name "
                         f"({', '.join(builtin_names())}) or a "
                         f"{'/'.join(MESH_SUFFIXES + CAD_SUFFIXES)} file",
                         stage="part")
    from .mesh import MeshSurface, read_mesh

    mesh = read_mesh(path, unit)
    kind = MeshSurface
    # Every section of a closed body is a loop, which the samplers do not take: its sides are
    # planned one by one, each an open surface in its own frame (twin.parts.sides).
    if faces == "all" and mesh.is_watertight:
        from .sides import SidedSurface

        kind = SidedSurface
    return kind(mesh, name=path.stem, source=str(path), unit=unit, faces=faces, up=up)


def part_info(surface: Surface) -> PartInfo:
    """What a plan records of its part."""
    lo, hi = (tuple(float(c) for c in corner) for corner in surface.bounds)
    return PartInfo(name=surface.name, source=surface.source, unit=surface.unit,
                    bounds=(lo, hi), sha256=surface.sha256, faces=surface.faces)
