"""One entry point from a `--part` argument to a Surface."""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import InputError
from ..model import PartInfo
from .builtin import DEFAULT_PART, builtin_names, load_builtin
from .surface import Surface

MESH_SUFFIXES = (".stl", ".obj", ".ply")
CAD_SUFFIXES = (".step", ".stp", ".iges", ".igs")
UNITS = ("mm", "m")
FACE_MODES = ("up", "all")


def load_part(spec: str | None = None, unit: str = "mm", faces: str = "up") -> Surface:
    """The part named by `spec`: None (the default built-in), a built-in name, a mesh file or a
    STEP/IGES file.

    unit : for mesh files only (built-in parts are in metres, STEP/IGES carry their unit).
    faces : for files: "up" or "all"; STEP/IGES also take face indices such as "0,3,5", as
        `twin parts --inspect FILE` lists them.
    """
    if unit not in UNITS:
        raise InputError(f"unit must be one of {', '.join(UNITS)}, got {unit!r}", stage="part")
    if faces not in FACE_MODES and not re.fullmatch(r"\s*\d+\s*(,\s*\d+\s*)*", faces):
        raise InputError(f"faces must be one of {', '.join(FACE_MODES)} or face indices such "
                         f"as 0,3,5 (STEP/IGES), got {faces!r}", stage="part")
    if spec is None:
        return load_builtin(DEFAULT_PART)
    if spec in builtin_names():
        return load_builtin(spec)
    # Resolved: the plan records the part's source, and a path relative to the folder 'twin plan'
    # ran in would be lost to a 'twin simulate' run anywhere else.
    path = Path(spec).resolve()
    suffix = path.suffix.lower()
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
    if not path.is_file():
        raise InputError(f"part file {spec} does not exist", stage="part")
    from .mesh import MeshSurface

    return MeshSurface.from_file(path, unit=unit, faces=faces)


def part_info(surface: Surface) -> PartInfo:
    """What a plan records of its part."""
    lo, hi = (tuple(float(c) for c in corner) for corner in surface.bounds)
    return PartInfo(name=surface.name, source=surface.source, unit=surface.unit,
                    bounds=(lo, hi), sha256=surface.sha256, faces=surface.faces)
