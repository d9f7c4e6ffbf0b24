"""The emulated point cloud and its PLY file.

The file is standard little-endian binary PLY (one `vertex` element), so CloudCompare, Open3D and
MeshLab open it directly; the per-point normal, incidence angle and profile (frame) index are extra
vertex properties. Coordinates are in the part frame, written in the part's own unit so the cloud
overlays the CAD model without a scale step; the unit is recorded in a header comment.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..fileio import atomic_write_bytes
from ..model import frozen_array

UNIT_SCALE = {"m": 1.0, "mm": 1000.0}

# PLY property name, PLY type, numpy type: doubles for coordinates (exact round trip, sub-um at
# any part size); single precision is plenty for unit normals and angles.
_PROPERTIES = (
    ("x", "double", "<f8"), ("y", "double", "<f8"), ("z", "double", "<f8"),
    ("nx", "float", "<f4"), ("ny", "float", "<f4"), ("nz", "float", "<f4"),
    ("incidence", "float", "<f4"), ("frame", "int", "<i4"),
)
_PLY_TYPES = {"double": "<f8", "float": "<f4", "float32": "<f4", "float64": "<f8",
              "int": "<i4", "int32": "<i4", "uint": "<u4", "uint32": "<u4", "short": "<i2",
              "ushort": "<u2", "uchar": "u1", "uint8": "u1", "char": "i1", "int8": "i1"}


def _sealed(values: Any, dtype: type) -> bool:
    """Whether `values` is an array of `dtype` no one else can write: read-only and owning its
    memory (an emulator's own result, handed over). Such arrays are kept, not copied: millions
    of points are copied in tenths of a second."""
    return (isinstance(values, np.ndarray) and values.dtype == dtype and values.base is None
            and not values.flags.writeable)


def _frozen(values: Any, shape: tuple[int | None, ...], what: str) -> np.ndarray:
    """`frozen_array(values, shape, what)`, without its copy for a sealed float array."""
    if not _sealed(values, np.float64):
        return frozen_array(values, shape, what)
    frozen_array(values[:0], shape, what)  # its shape check, on no rows
    if not np.isfinite(values).all():
        raise InputError(f"{what} contains NaN or infinite values", stage="model")
    return values


@dataclass(frozen=True, eq=False)
class Cloud:
    """Points captured by the emulated scanner, in the part frame.

    points : (n, 3) float, m.
    normals : (n, 3) float, unit surface normals at the points, towards the scanner.
    incidence : (n,) float, angle between the laser ray and the normal, rad.
    frame : (n,) int, index of the laser profile (frame) that captured the point.
    """

    points: np.ndarray
    normals: np.ndarray
    incidence: np.ndarray
    frame: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", _frozen(self.points, (None, 3), "cloud points"))
        object.__setattr__(self, "normals", _frozen(self.normals, (None, 3), "cloud normals"))
        object.__setattr__(self, "incidence",
                           _frozen(self.incidence, (None,), "cloud incidence"))
        frame = self.frame
        if not _sealed(frame, np.int64) or frame.ndim != 1:
            frame = np.array(frame, dtype=np.int64).reshape(-1)
            frame.flags.writeable = False
        object.__setattr__(self, "frame", frame)
        n = len(self.points)
        if not (len(self.normals) == len(self.incidence) == len(self.frame) == n):
            raise InputError("cloud arrays must all have one row per point", stage="laser")

    def __len__(self) -> int:
        return len(self.points)

    @classmethod
    def empty(cls) -> Cloud:
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=int))


def _dtype() -> np.dtype:
    return np.dtype([(name, np_type) for name, _, np_type in _PROPERTIES])


def ply_bytes(cloud: Cloud, unit: str = "m") -> memoryview:
    """The binary little-endian PLY of `cloud`, coordinates in `unit` ("m" or "mm"), as one
    buffer: the rows are written in place after the header, never copied (tens of MB)."""
    if unit not in UNIT_SCALE:
        raise InputError(f"unknown cloud unit {unit!r}; use one of {', '.join(UNIT_SCALE)}",
                         stage="laser")
    header = ("\n".join([
        "ply", "format binary_little_endian 1.0", "comment twin laser emulation, part frame",
        f"comment unit {unit}", "comment incidence in radians, frame = laser profile index",
        f"element vertex {len(cloud)}",
        *(f"property {ply_type} {name}" for name, ply_type, _ in _PROPERTIES),
        "end_header"]) + "\n").encode("ascii")
    dtype = _dtype()
    buffer = np.empty(len(header) + len(cloud) * dtype.itemsize, dtype=np.uint8)
    buffer[:len(header)] = np.frombuffer(header, dtype=np.uint8)
    rows = buffer[len(header):].view(dtype)

    def columns(first: str) -> np.ndarray:
        # Three consecutive properties of the rows as one (n, 3) array: one pass, not three.
        field = rows[first]
        return np.lib.stride_tricks.as_strided(field, shape=(len(cloud), 3),
                                               strides=(dtype.itemsize, field.itemsize))

    np.multiply(cloud.points, UNIT_SCALE[unit], out=columns("x"))
    columns("nx")[:] = cloud.normals
    rows["incidence"] = cloud.incidence
    rows["frame"] = cloud.frame
    return memoryview(buffer)


def write_ply(path: str | os.PathLike[str], cloud: Cloud, unit: str = "m") -> Path:
    """Write `cloud` atomically as binary PLY; see `ply_bytes`."""
    return atomic_write_bytes(path, ply_bytes(cloud, unit))


def read_ply(path: str | os.PathLike[str]) -> tuple[Cloud, str]:
    """Read a PLY written by `write_ply` (or any binary little-endian vertex PLY with the same
    properties) -> (cloud in metres, the unit the file was written in)."""
    data = Path(path).read_bytes()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise InputError(f"{path} is not a PLY file", stage="laser")
    lines = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in lines:
        raise InputError(f"{path}: only binary little-endian PLY is read", stage="laser")
    unit, count, fields, element = "m", 0, [], None
    for line in lines:
        words = line.split()
        if words[:2] == ["comment", "unit"]:
            unit = words[2]
        elif words[0] == "element":
            element = words[1]
            if element == "vertex":
                count = int(words[2])
        elif words[0] == "property" and element == "vertex":
            fields.append((words[-1], _PLY_TYPES[words[1]]))
    body = end + len("end_header\n")
    rows = np.frombuffer(data, dtype=np.dtype(fields), count=count, offset=body)
    scale = UNIT_SCALE.get(unit, 1.0)
    cloud = Cloud(points=np.stack([rows[k] for k in "xyz"], axis=1) / scale,
                  normals=np.stack([rows[k] for k in ("nx", "ny", "nz")], axis=1),
                  incidence=rows["incidence"], frame=rows["frame"])
    return cloud, unit
