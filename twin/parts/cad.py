"""STEP and IGES parts through OpenCascade (cadquery-ocp, the `cad` extra), evaluated exactly.

Reading: OpenCascade converts the file's length unit (STEP: the SI_UNIT of the file, reported by
STEPControl_Reader.FileUnits; IGES: the global section's unit flag) to the session unit, which is
set to metres (STEP: SetSystemLengthUnit(1000) in mm; IGES: the global section's cascade unit).
A file with syntax errors is refused before the transfer, and the whole read is done in a
forked child, because OpenCascade dies of SIGSEGV on some broken files, or never finishes; the
process goes on from the child's shape in OpenCascade's binary BRep (see _read_in_child).

Evaluation: every face becomes a NURBS patch, its Geom_BSplineSurface as stored (B-spline faces
keep their own parametrisation) or GeomConvert's exact rational form of an analytic surface
(plane, cylinder, cone, sphere, torus, revolution/extrusion) over the face's UV bounds. Points,
normals and curvature are then numpy evaluations of the rational tensor-product formula, so a
section costs vectorised arithmetic rather than one OpenCascade call per point.

Sections: a face that is its whole patch (any surface kind) or a trimmed B-spline face is cut
without OpenCascade's intersection (_contour_pieces): marching squares trace the plane's
contour x = c on a grid of the patch (every knot span cut in a few steps), each contour's ends
are solved on the patch's sides (1-D Newton along the side's poles), and a trimmed face's edges
(their curves in the patch's parameters, sampled once a face) give where the boundary crosses
the plane (brentq on the edge's curve), which splits the contour; the stretches between are
kept where they lie inside the boundary (even-odd rule on the sampled edges). Other faces (a
trimmed analytic face, whose edges are not in the patch's parameters) are cut by GeomInt_IntSS
and kept where the face classifier says (ends by bisection). Either only seeds the curve: on
each piece the curve runs along the face parameter w (u or v) that moves most across it, and
the other parameter is solved by Newton so that x(u, w) = c to rounding, which puts every point
exactly on both the face and the plane, and gives exact derivatives by implicit
differentiation. Newton starts from the cubic Hermite interpolant of the seeds (or of the
piece's densest solve so far, the arc table's), so it takes a step or two. Pieces are chained
in +Y order and given parameter intervals in proportion to their lengths, so a section crosses
face boundaries seamlessly: the end of one piece is the start of the next. Pieces apart (a
hole) follow each other, the gap taking no parameter range, as in mesh sections. A face whose
planes x = const are iso-lines (the built-in parts) gets exactly the built-in parametrisation,
so every sampler decides as on the built-in.
The spine is the same cut by the plane y = the middle of the chosen faces, along +X.

An untrimmed B-spline face whose coordinate along the plane's axis is constant along one
parameter and monotone along the other (CadFace.iso_runs: every built-in part written to STEP,
extrusions and lofts along the sweep) is cut without OpenCascade: the plane is one whole
iso-line, its parameter found by a bracketed 1-D Newton solve, and the points along it are 1-D
rational B-spline evaluations of the poles blended across (the same curve as the general path
to ~1e-16 m; nothing is solved per point).

Normals point out of the solid: OpenCascade's face orientation (TopAbs_REVERSED flips Su x Sv).
A face that bounds no solid (a sheet) is turned to face +Z, the scanning side.

Which faces: "up" (default) takes the faces whose area-weighted mean outward normal lies within
75 degrees of +Z (as for meshes); "all" every face; or indices "0,3,5" as
`twin parts --inspect FILE` lists them.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import signal
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import cache, cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..fileio import atomic_write_bytes
from ..geometry.curve import Curve
from .bspline import _N_PARTIALS, _PARTIALS, KnotBasis, closest_params
from .mesh import MAX_SIZE, MIN_SIZE, UP_MAX_TILT_DEG
from .surface import Surface

if TYPE_CHECKING:
    from scipy.interpolate import BSpline

# The same limits as mesh parts: "up" tilts at most UP_MAX_TILT_DEG from +Z; a part outside
# [MIN_SIZE, MAX_SIZE] metres across is in the wrong unit (DESIGN.md: caught and named).
UP_COS = math.cos(math.radians(UP_MAX_TILT_DEG))
PLAUSIBLE_SIZE = (MIN_SIZE, MAX_SIZE)
UNIT_NAMES = {"millimetre": "mm", "metre": "m", "centimetre": "cm", "micrometre": "um",
              "inch": "in", "foot": "ft", "MM": "mm", "M": "m", "CM": "cm", "IN": "in",
              "INCH": "in", "FT": "ft", "UM": "um", "MIL": "mil", "KM": "km"}
_SEEDS_PER_EDGE = 33
_NEWTON = 40
_START_GRID = (65, 65)
# The grid a plane's contour is traced on (_grid_axis): cells along each patch parameter.
_GRID_CELLS = 64
_GRID_MAX = 512
# Samples of a trim edge, for the crossings' brackets and the inside test.
_TRIM_SAMPLES = 129
# A solve of more points than this starts the later ones on its piece (PlaneCurve._solve).
_DENSE_START = 256
# Points whose partials are combined at once on a general piece (PlaneCurve._solve).
_BLOCK = 512
# Back steps along a contour up to this share of its travel are the grid's error, not a turn.
_TURN_SLACK = 1e-3
_JOIN_TOL = 1e-6
_MESH_DEFLECTION = 5e-5
# A trial read that takes longer than this is taken for one that never ends (some mangled files
# send OpenCascade into a loop): 30 s, plus 2 s per MB for big real parts. The built-in part's
# 181 KB STEP file reads in 0.3 s.
READ_LIMIT_S = 30.0
READ_LIMIT_S_PER_MB = 2.0


@cache
def occ() -> None:
    """Import OpenCascade once, or say how to install it; silence its console messages."""
    try:
        from OCP.Message import Message, Message_PrinterOStream
    except ImportError:
        raise InputError("STEP/IGES import needs OpenCascade: pip install .[cad]",
                         stage="part") from None
    # Its default printer writes transfer statistics to stdout, which is the user's.
    Message.DefaultMessenger_s().RemovePrinters(Message_PrinterOStream.get_type_descriptor_s())


# --- NURBS patches --------------------------------------------------------------------------


def _rational(h: list[np.ndarray]) -> list[np.ndarray]:
    """Homogeneous partials [A, A_u, A_v, A_uu, A_uv, A_vv] (each (n, 4): w*xyz, w) -> the
    partials of S = A/W by the quotient rule; (n, 3) each."""
    a = [x[:, :3] for x in h]
    w = [x[:, 3:] for x in h]
    s = a[0] / w[0]
    out = [s]
    if len(h) > 1:
        su = (a[1] - w[1] * s) / w[0]
        sv = (a[2] - w[2] * s) / w[0]
        out += [su, sv]
    if len(h) > 3:
        out += [(a[3] - 2 * w[1] * su - w[3] * s) / w[0],
                (a[4] - w[1] * sv - w[2] * su - w[4] * s) / w[0],
                (a[5] - 2 * w[2] * sv - w[5] * s) / w[0]]
    return out


def _partials_of(h: np.ndarray, order: int) -> list[np.ndarray]:
    """Homogeneous partials (n, i, j, 4) of orders i in u, j in v -> the partials of S to
    `order` in _PARTIALS order, each (n, 3)."""
    return _rational([h[:, i, j] for i, j in _PARTIALS[: _N_PARTIALS[order]]])


class Patch:
    """A rational tensor-product B-spline patch (one face's surface), evaluated with numpy.

    poles : (nu, nv, 3) float, m; weights : (nu, nv) float > 0; knots_u, knots_v : clamped flat
    knot vectors; degree : (p, q).
    """

    def __init__(self, poles: np.ndarray, weights: np.ndarray, knots_u: np.ndarray,
                 knots_v: np.ndarray, degree: tuple[int, int]) -> None:
        self.degree = degree
        self._hpoles = np.concatenate([poles * weights[..., None], weights[..., None]], axis=2)
        self.knots = (np.asarray(knots_u, dtype=float), np.asarray(knots_v, dtype=float))
        self._basis = tuple(KnotBasis(k, d) for k, d in zip(self.knots, degree, strict=True))
        self.u_range = (float(knots_u[degree[0]]), float(knots_u[-degree[0] - 1]))
        self.v_range = (float(knots_v[degree[1]]), float(knots_v[-degree[1] - 1]))
        self._tables: dict[str, np.ndarray] = {}

    def grid_params(self, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
        return np.linspace(*self.u_range, nu), np.linspace(*self.v_range, nv)

    def grid_partials(self, u: np.ndarray, v: np.ndarray, order: int = 0) -> list[np.ndarray]:
        """u : (mu,), v : (mv,) -> partials on the grid, each (mu, mv, 3)."""
        uu, vv = np.meshgrid(u, v, indexing="ij")
        return [p.reshape(*uu.shape, 3) for p in self.partials(uu.ravel(), vv.ravel(), order)]

    @cached_property
    def _cells(self) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...], np.ndarray]:
        """The patch as a polynomial on each knot cell, in the cell's own coordinates
        s = (u - u_i) / (u_i+1 - u_i) and r alike, both in [0, 1]: per parameter the cells'
        first knots and inverse widths, and the coefficients of s^a r^b, (cells_u cells_v,
        p + 1, q + 1, 4), which `homogeneous` contracts with `basis`'s powers as it would
        contract poles with B-spline functions. The
        coefficients are the Taylor expansion at the cell's first corner (exact for the
        polynomial the cell is); powers cost a few products where the Cox-de Boor recursion
        costs tens of array operations."""
        starts, inverse = [], []
        for k, d in zip(self.knots, self.degree, strict=True):
            breaks = np.unique(k[d: len(k) - d])
            starts.append(breaks[:-1])
            inverse.append(1.0 / np.diff(breaks))
        cu, cv = (a.ravel() for a in np.meshgrid(np.arange(len(starts[0])),
                                                  np.arange(len(starts[1])), indexing="ij"))
        (p, q), fact = self.degree, np.cumprod([1.0, *range(1, max(self.degree) + 1)])
        corner = self.homogeneous(
            *(self._knot_basis(which, first[cells], d)
              for which, first, cells, d in ((0, starts[0], cu, p), (1, starts[1], cv, q))),
            grid=self._hpoles)
        su = (1.0 / inverse[0][cu])[:, None] ** np.arange(p + 1) / fact[: p + 1]
        sv = (1.0 / inverse[1][cv])[:, None] ** np.arange(q + 1) / fact[: q + 1]
        coef = corner * su[:, :, None, None] * sv[:, None, :, None]
        return tuple(starts), tuple(inverse), coef

    def _cell_table(self, columns: slice | list[int]) -> np.ndarray:
        """_cells' coefficients of the columns asked, (cells, p + 1, (q + 1) columns), the cell
        (cu, cv) at row cu * cells_v + cv: one gather a point fetches its cell."""
        key = str(columns)
        if key not in self._tables:
            coef = self._cells[2][..., columns]
            self._tables[key] = np.ascontiguousarray(coef.reshape(len(coef), coef.shape[1], -1))
        return self._tables[key]

    def _knot_basis(self, which: int, x: np.ndarray,
                    order: int) -> tuple[np.ndarray, np.ndarray]:
        """As `basis`, in B-spline functions: the first acting pole of _hpoles."""
        idx, vals = self._basis[which].local(x, order)
        return idx[:, 0], np.stack(vals, axis=1)

    def basis(self, which: int, x: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
        """Parameter `which` (0: u, 1: v) at x : (n,), clipped to the patch -> the knot cell
        along that parameter (n,) and the powers of the cell coordinate with their derivatives
        in x to `order`, (n, order + 1, degree + 1)."""
        x = np.clip(np.asarray(x, dtype=float), *(self.u_range, self.v_range)[which])
        starts, inverse = self._cells[0][which], self._cells[1][which]
        d = self.degree[which]
        cell = np.clip(np.searchsorted(starts, x, side="right") - 1, 0, len(starts) - 1)
        s = (x - starts[cell]) * inverse[cell]
        powers = np.empty((len(x), d + 1))
        powers[:, 0] = 1.0
        for k in range(1, d + 1):
            powers[:, k] = powers[:, k - 1] * s
        out = np.zeros((len(x), order + 1, d + 1))
        out[:, 0] = powers
        scale = np.ones(len(x))
        for m in range(1, min(order, d) + 1):
            scale = scale * inverse[cell]
            falling = [math.perm(k, m) for k in range(m, d + 1)]  # d^m s^k / ds^m = k!/(k-m)!
            out[:, m, m:] = powers[:, : d + 1 - m] * (np.array(falling) * scale[:, None])
        return cell, out

    def homogeneous(self, bu: tuple[np.ndarray, np.ndarray], bv: tuple[np.ndarray, np.ndarray],
                    columns: slice | list[int] = slice(None),
                    grid: np.ndarray | None = None) -> np.ndarray:
        """The homogeneous partials d^i/du^i d^j/dv^j of (w x, w y, w z, w) for every order i
        of `bu` and j of `bv` (as `basis` gives them), the columns asked: (n, i, j, columns).
        grid: the poles (for `_knot_basis`); None: _cells' coefficients (for `basis`)."""
        (iu, nu), (iv, nv) = bu, bv
        p, q = self.degree
        n, i, j = len(iu), nu.shape[1], nv.shape[1]
        if grid is None:
            local = np.take(self._cell_table(columns), iu * len(self._cells[0][1]) + iv, axis=0)
        else:
            flat = grid.reshape(-1, 4)[:, columns]
            rows = (iu[:, None, None] + np.arange(p + 1)[:, None]) * grid.shape[1] \
                + iv[:, None, None] + np.arange(q + 1)
            # Only (p+1) x (q+1) poles act at a parameter.
            local = np.take(flat, rows.reshape(n, -1), axis=0).reshape(n, p + 1, -1)
        # Contract along u, then along v.
        along_u = np.matmul(nu, local).reshape(n, i, q + 1, -1).transpose(0, 2, 1, 3)
        both = np.matmul(nv, along_u.reshape(n, q + 1, -1)).reshape(n, j, i, -1)
        return both.transpose(0, 2, 1, 3)

    def combine(self, bu: tuple[np.ndarray, np.ndarray], bv: tuple[np.ndarray, np.ndarray],
                order: int) -> list[np.ndarray]:
        """The partials of S to `order` (see `partials`) from bases to at least that order."""
        h = self.homogeneous((bu[0], bu[1][:, : order + 1]), (bv[0], bv[1][:, : order + 1]))
        return _partials_of(h, order)

    def partials(self, u: np.ndarray, v: np.ndarray, order: int = 2) -> list[np.ndarray]:
        """u, v : (n,) -> [S], [S, S_u, S_v] or all six partials to order 2, each (n, 3)."""
        return self.combine(self.basis(0, u, order), self.basis(1, v, order), order)

    def points(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.partials(u, v, order=0)[0]

    @cached_property
    def contour_grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The grid planes are contoured on (_contour_pieces): u (mu,), v (mv,) and the patch
        points there (mu, mv, 3)."""
        gu = _grid_axis(self._basis[0], *self.u_range)
        gv = _grid_axis(self._basis[1], *self.v_range)
        return gu, gv, self.grid_partials(gu, gv)[0]

    @cached_property
    def start_tree(self):
        """Where `closest_params` starts (as BSplineSurface.start_tree)."""
        from scipy.spatial import cKDTree

        gu, gv = self.grid_params(*_START_GRID)
        uu, vv = np.meshgrid(gu, gv, indexing="ij")
        return cKDTree(self.grid_partials(gu, gv)[0].reshape(-1, 3)), uu.ravel(), vv.ravel()

    def closest_params(self, points: np.ndarray,
                       start: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """points : (n, 3) -> (u, v), each (n,), of the closest patch points (the same solve as
        the built-in parts', twin.parts.bspline.closest_params), from `start` (n, 2) if given."""
        return closest_params(self, points, start)

    def area_normal(self, n: int = 33) -> np.ndarray:
        """(3,) area-weighted mean of Su x Sv over an n x n parameter grid (not normalised)."""
        _, su, sv = self.grid_partials(*self.grid_params(n, n), order=1)
        return np.cross(su, sv).reshape(-1, 3).mean(axis=0)


def _patch_of(face) -> Patch:
    """The face's surface as an exact NURBS patch over the face's UV bounds."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepTools import BRepTools
    from OCP.Geom import Geom_RectangularTrimmedSurface
    from OCP.GeomConvert import GeomConvert

    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    trimmed = Geom_RectangularTrimmedSurface(BRep_Tool.Surface_s(face), u0, u1, v0, v1)
    srf = GeomConvert.SurfaceToBSplineSurface_s(trimmed)
    if srf.IsUPeriodic():
        srf.SetUNotPeriodic()
    if srf.IsVPeriodic():
        srf.SetVNotPeriodic()
    nu, nv = srf.NbUPoles(), srf.NbVPoles()
    poles = np.array([[(p.X(), p.Y(), p.Z()) for p in (srf.Pole(i, j) for j in range(1, nv + 1))]
                      for i in range(1, nu + 1)])
    weights = np.array([[srf.Weight(i, j) for j in range(1, nv + 1)] for i in range(1, nu + 1)])
    flat = [srf.UKnotSequence(), srf.VKnotSequence()]
    ku, kv = (np.array([a.Value(i) for i in range(a.Lower(), a.Upper() + 1)]) for a in flat)
    if not (np.all(np.isfinite(poles)) and np.all(weights > 0)):
        raise InputError("a face has NaN, infinite or non-positive control data", stage="part")
    return Patch(poles, weights, ku, kv, (srf.UDegree(), srf.VDegree()))


# --- reading --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CadFace:
    """One face of a CAD part, as `twin parts --inspect` lists it.

    index : 0-based, in OpenCascade's face map order (stable for a given file).
    kind : surface type ("bspline", "plane", "cylinder", ...); area : m^2.
    normal : (3,) unit area-weighted mean normal, out of the solid (or towards +Z for a sheet).
    in_solid : whether the face bounds a solid.
    box : (2, 3) its OpenCascade optimal box, m; vertices : (k, 3) its vertices, m.
    """

    index: int
    kind: str
    area: float
    normal: np.ndarray
    in_solid: bool
    face: object
    patch: Patch
    sign: float
    box: np.ndarray
    vertices: np.ndarray

    @property
    def faces_up(self) -> bool:
        return bool(self.normal[2] >= UP_COS)

    @cached_property
    def whole(self) -> bool:
        """Whether the face is its whole patch, of any surface kind: one wire whose edges all
        lie on the sides of the face's parameter box (no trim, no hole)."""
        from OCP.BRepTools import BRepTools
        from OCP.TopAbs import TopAbs_WIRE
        from OCP.TopExp import TopExp_Explorer

        box = np.reshape(BRepTools.UVBounds_s(self.face), (2, 2))
        tol = 1e-9 * np.ptp(box, axis=1)
        wires = TopExp_Explorer(self.face, TopAbs_WIRE)
        wires.Next()
        if wires.More():
            return False
        for curve in self._edge_curves():
            uv = np.array([curve.Value(t).Coord() for t in
                           np.linspace(curve.FirstParameter(), curve.LastParameter(), 9)])
            on_side = np.abs(uv[:, :, None] - box[None]) <= tol[None, :, None]  # (9, 2, 2)
            if not on_side.all(axis=0).any():  # every sample on one and the same side
                return False
        return True

    @cached_property
    def untrimmed(self) -> bool:
        """Whether the face is a B-spline face that is its whole patch (see `whole`)."""
        return self.kind == "bspline" and self.whole

    @cached_property
    def trim(self) -> _Trim | None:
        """A trimmed B-spline face's boundary (its curves on the face are in the patch's own
        parameters), sampled for contouring; None for any other face."""
        if self.kind != "bspline" or self.whole:
            return None
        curves = self._edge_curves()
        ts = [np.linspace(c.FirstParameter(), c.LastParameter(), _TRIM_SAMPLES) for c in curves]
        uvs = [np.array([c.Value(float(x)).Coord() for x in t]) for c, t in zip(curves, ts,
                                                                                   strict=True)]
        xyz = [self.patch.points(uv[:, 0], uv[:, 1]) for uv in uvs]
        from OCP.BRep import BRep_Tool

        return _Trim(BRep_Tool.Surface_s(self.face), tuple(curves), tuple(ts), tuple(uvs),
                     tuple(xyz))

    def _edge_curves(self) -> list:
        """The face's edges as curves in its parameter plane (BRepAdaptor_Curve2d)."""
        from OCP.BRepAdaptor import BRepAdaptor_Curve2d
        from OCP.TopAbs import TopAbs_EDGE
        from OCP.TopExp import TopExp_Explorer
        from OCP.TopoDS import TopoDS

        curves, edges = [], TopExp_Explorer(self.face, TopAbs_EDGE)
        while edges.More():
            curves.append(BRepAdaptor_Curve2d(TopoDS.Edge(edges.Current()), self.face))
            edges.Next()
        return curves

    @cached_property
    def iso_runs(self) -> tuple[int | None, int | None, int | None]:
        """Per axis, the parameter (0: u, 1: v) along which that coordinate of the face is
        constant, so that a plane axis = c cuts the untrimmed face in one whole iso-line of the
        other parameter: the poles keep the coordinate along it, the weights factor into u and
        v parts, and the coordinate is strictly monotone along the other (then, by variation
        diminishing, the plane crosses it at most once). None where that does not hold."""
        if not self.untrimmed:
            return None, None, None
        h = self.patch._hpoles
        w = h[..., 3]
        separable = np.allclose(w * w[0, 0], np.outer(w[:, 0], w[0]), rtol=1e-14, atol=0.0)
        runs = []
        for axis in range(3):
            x = h[..., axis] / w
            tol = 4 * np.finfo(float).eps * np.abs(x).max()
            found = None
            for run in (0, 1):
                steps = np.diff(x.take(0, axis=run))
                if (separable and np.ptp(x, axis=run).max() <= tol
                        and (np.all(steps > 0) or np.all(steps < 0))):
                    found = run
            runs.append(found)
        return runs[0], runs[1], runs[2]


@dataclass(frozen=True, eq=False)
class CadModel:
    """A STEP/IGES file read into metres: its shape, the file's unit and its faces."""

    path: Path
    shape: object
    unit: str
    faces: tuple[CadFace, ...]


def _read_shape(path: Path):
    """(shape in metres, unit name of the file)."""
    from OCP.IFSelect import IFSelect_ReturnStatus

    is_step = path.suffix.lower() in (".step", ".stp")
    if is_step:
        from OCP.collections import Sequence_TCollection_AsciiString
        from OCP.STEPControl import STEPControl_Reader

        reader = STEPControl_Reader()
    else:
        from OCP.IGESControl import IGESControl_Reader

        reader = IGESControl_Reader()
    status = reader.ReadFile(str(path))
    kind = "STEP" if is_step else "IGES"
    if status != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise InputError(f"{path.name}: not a readable {kind} file (OpenCascade: "
                         f"{status.name.removeprefix('IFSelect_Ret')}); export it again",
                         stage="part")
    check = (reader.StepModel() if is_step else reader.Model()).GlobalCheck()
    if check.HasFailed():  # a parse error: transferring the rest can crash OpenCascade
        raise InputError(f"{path.name}: not a valid {kind} file, {check.NbFails()} syntax "
                         f"error(s), the first: {check.CFail(1)}; export it again", stage="part")
    if is_step:
        names = [Sequence_TCollection_AsciiString() for _ in range(3)]
        reader.FileUnits(*names)
        lengths = [names[0].Value(i).ToCString() for i in range(1, names[0].Size() + 1)]
        unit = lengths[0] if lengths else "millimetre"
        reader.SetSystemLengthUnit(1000.0)
    else:
        model = reader.IGESModel()
        section = model.GlobalSection()
        unit = section.UnitName().ToCString() if section.UnitName() is not None else "MM"
        section.SetCascadeUnit(1000.0)
        model.SetGlobalSection(section)
    reader.TransferRoots()
    if reader.NbShapes() == 0:
        raise InputError(f"{path.name}: the file holds no shape OpenCascade can transfer",
                         stage="part")
    return reader.OneShape(), UNIT_NAMES.get(unit, unit)


def _read_limit(path: Path) -> float:
    return READ_LIMIT_S + READ_LIMIT_S_PER_MB * path.stat().st_size / 1e6


def _read_in_child(path: Path, folder: Path) -> str:
    """OpenCascade's read and transfer of `path`, done in a forked child: "" when it ends,
    "crashes" or "hangs". On success the child leaves the transferred shape (metres) in
    `folder`/shape.bin (OpenCascade's binary BRep, exact doubles) and the file's unit in
    unit.txt; on an InputError, its message in error.txt.

    On some broken files (dangling references, mangled entities) the STEP/IGES transfer dies
    with SIGSEGV, which no exception handler can catch, or never ends. Whether it dies can
    depend on what the process's heap held before (a child that read a file cleanly did not
    mean its parent would: seen in the fuzz tests), so the parent never parses the file
    itself; it reads the child's BRep, which holds no parsing. Without fork (Windows) the file
    is read in the process.
    """
    pid = os.fork()
    if pid == 0:  # the child
        try:
            import faulthandler

            from OCP.BinTools import BinTools

            faulthandler.disable()  # its death is expected and reported by the parent
            try:
                model = _build(path)
            except InputError as exc:
                (folder / "error.txt").write_text(str(exc))
            else:
                (folder / "unit.txt").write_text(model.unit)
                BinTools.Write_s(model.shape, str(folder / "shape.bin"))
        finally:
            os._exit(0)
    deadline, pause = time.monotonic() + _read_limit(path), 1e-3
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return "" if os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0 else "crashes"
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return "hangs"
        time.sleep(pause)
        pause = min(2 * pause, 0.05)


def read_cad(path: str | os.PathLike[str]) -> CadModel:
    """Read a STEP/IGES file, refusing unreadable, empty or implausibly sized ones."""
    import tempfile

    from .load import check_part_file

    occ()
    path = Path(path)
    check_part_file(path)  # before OpenCascade opens it: a FIFO would block it for ever
    if path.stat().st_size == 0:
        raise InputError(f"{path.name}: the file is empty", stage="part")
    if not hasattr(os, "fork"):
        return _build(path)
    with tempfile.TemporaryDirectory(prefix="twin-cad-") as tmp:
        folder = Path(tmp)
        trial = _read_in_child(path, folder)
        if trial == "crashes":
            raise InputError(f"{path.name}: OpenCascade crashes reading this file (it is "
                             "broken); export it again", stage="part")
        if trial == "hangs":
            raise InputError(f"{path.name}: OpenCascade did not finish reading this file in "
                             f"{_read_limit(path):.0f} s (it is likely broken); export it "
                             "again", stage="part")
        if (folder / "error.txt").is_file():
            raise InputError((folder / "error.txt").read_text(), stage="part")
        if not (folder / "shape.bin").is_file():
            raise InputError(f"{path.name}: OpenCascade read this file but left no shape (it "
                             "is likely broken); export it again", stage="part")
        return _build(path, read=lambda _: _read_binary(folder))


def _read_binary(folder: Path):
    """(shape, unit) as the child of _read_in_child left them in `folder`."""
    from OCP.BinTools import BinTools
    from OCP.TopoDS import TopoDS_Shape

    shape = TopoDS_Shape()
    BinTools.Read_s(shape, str(folder / "shape.bin"))
    return shape, (folder / "unit.txt").read_text()


def _build(path: Path, read: Callable[[Path], tuple[Any, str]] = _read_shape) -> CadModel:
    """The OpenCascade side of read_cad: the shape (`read`: (shape in metres, the file's unit)),
    its faces as patches, and the checks."""
    from OCP.BRepGProp import BRepGProp
    from OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as ShapeMap
    from OCP.GProp import GProp_GProps
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED, TopAbs_SOLID
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS

    try:
        shape, unit = read(path)
        face_map, solid_faces = ShapeMap(), ShapeMap()
        TopExp.MapShapes_s(shape, TopAbs_FACE, face_map)
        solids = ShapeMap()
        TopExp.MapShapes_s(shape, TopAbs_SOLID, solids)
        for i in range(1, solids.Size() + 1):
            TopExp.MapShapes_s(solids.FindKey(i), TopAbs_FACE, solid_faces)
        faces = []
        for i in range(1, face_map.Size() + 1):
            face = TopoDS.Face(face_map.FindKey(i))
            patch = _patch_of(face)
            props = GProp_GProps()
            BRepGProp.SurfaceProperties_s(face, props)
            sign = -1.0 if face.Orientation() == TopAbs_REVERSED else 1.0
            in_solid = solid_faces.Contains(face)
            mean = sign * patch.area_normal()
            if not in_solid and mean[2] < 0:
                sign, mean = -sign, -mean
            norm = float(np.linalg.norm(mean))
            if not (math.isfinite(norm) and norm > 0 and props.Mass() > 0):
                raise InputError(f"{path.name}: face {i - 1} is degenerate (zero area)",
                                 stage="part")
            faces.append(CadFace(i - 1, _kind(face), float(props.Mass()), mean / norm,
                                 in_solid, face, patch, sign, *_face_box(face)))
    except InputError:
        raise
    except Exception as exc:  # OpenCascade's own failures on a broken file
        raise InputError(f"{path.name}: OpenCascade cannot use this file "
                         f"({type(exc).__name__}: {exc}); export it again", stage="part") from None
    if not faces:
        raise InputError(f"{path.name}: the file holds no faces (only curves or points?)",
                         stage="part")
    model = CadModel(path, shape, unit, tuple(faces))
    size = float(np.ptp(_bounds(faces), axis=0).max())
    lo, hi = PLAUSIBLE_SIZE
    if not lo <= size <= hi:
        raise InputError(f"{path.name}: the part is {size:.4g} m across in the file's unit "
                         f"({unit}); a part between {lo * 1e3:g} mm and {hi:g} m is expected: "
                         "is the unit in the file wrong?", stage="part")
    return model


def _kind(face) -> str:
    from OCP.BRepAdaptor import BRepAdaptor_Surface

    name = BRepAdaptor_Surface(face).GetType().name.removeprefix("GeomAbs_")
    return {"BSplineSurface": "bspline", "BezierSurface": "bezier",
            "SurfaceOfRevolution": "revolution", "SurfaceOfExtrusion": "extrusion",
            "OffsetSurface": "offset", "OtherSurface": "other"}.get(name, name.lower())


def _face_box(face) -> tuple[np.ndarray, np.ndarray]:
    """A face's OpenCascade optimal box without its gap (2, 3) and its vertices (k, 3), m:
    computed once a face (0.3 s on a 400 mm bicubic sheet)."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRep import BRep_Tool
    from OCP.BRepBndLib import BRepBndLib
    from OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as ShapeMap
    from OCP.TopAbs import TopAbs_VERTEX
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS

    box, vertices = Bnd_Box(), ShapeMap()
    BRepBndLib.AddOptimal_s(face, box, False, False)
    TopExp.MapShapes_s(face, TopAbs_VERTEX, vertices)
    gap = box.GetGap()
    lo, hi = box.CornerMin(), box.CornerMax()
    out = np.array([[lo.X() + gap, lo.Y() + gap, lo.Z() + gap],
                    [hi.X() - gap, hi.Y() - gap, hi.Z() - gap]])
    pts = np.array([BRep_Tool.Pnt_s(TopoDS.Vertex(vertices.FindKey(i))).Coord()
                    for i in range(1, vertices.Size() + 1)]).reshape(-1, 3)
    return out, pts


def _bounds(faces: Iterable[CadFace]) -> np.ndarray:
    """(2, 3) bounding box of the faces, m: OpenCascade's optimal box, whose sides may stand
    up to ~1e-7 m out (its confusion tolerance, on some surface types only), snapped to a face
    vertex that lies on a side within 1e-6 m, which makes the box exact where an extreme is a
    vertex (the sweep range of a part bounded by planes x = const, say). Elsewhere a side may be
    ~1e-7 m off either way; a plane just inside a boundary still cuts the face (CadSurface._cut)."""
    faces = list(faces)
    out = np.array([np.min([f.box[0] for f in faces], axis=0),
                    np.max([f.box[1] for f in faces], axis=0)])
    pts = np.concatenate([f.vertices for f in faces])
    for side, pick in ((0, np.min), (1, np.max)):
        near = np.abs(pts - out[side]) <= 1e-6
        for axis in range(3):
            if near[:, axis].any():
                out[side, axis] = pick(pts[near[:, axis], axis])
    return out


def parse_faces(faces: str, model: CadModel) -> tuple[int, ...]:
    """'up', 'all' or '0,3,5' -> the chosen face indices (sorted, unique)."""
    n = len(model.faces)
    if faces == "all":
        return tuple(range(n))
    if faces == "up":
        chosen = tuple(f.index for f in model.faces if f.faces_up)
        if not chosen:
            raise InputError(f"{model.path.name}: no face faces +Z (the scanning side); choose "
                             f"faces with --faces (see 'twin parts --inspect {model.path}')",
                             stage="part")
        return chosen
    try:
        idx = sorted({int(s) for s in faces.split(",") if s.strip()})
    except ValueError:
        raise InputError(f"--faces {faces!r}: expected 'up', 'all' or face indices like 0,3,5",
                         stage="part") from None
    if not idx or idx[0] < 0 or idx[-1] >= n:
        raise InputError(f"--faces {faces!r}: {model.path.name} has faces 0..{n - 1} "
                         f"(see 'twin parts --inspect {model.path}')", stage="part")
    return tuple(idx)


# --- sections -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Piece:
    """The part of a plane curve on one face: w (parameter `run`) from w0 to w1, the other
    parameter solved on the plane; seeds (w sorted) start the solve, with their slopes do/dw
    (seed_d) where they were solved exactly (a Hermite start). iso: on an iso-line (the
    other parameter constant, CadFace.iso_runs), the 1-D B-spline along w of the homogeneous
    point and its first and second derivatives across, 12 coefficients a pole (scipy's
    BSpline; 9, the point's own, where the patch is not rational); then nothing is solved."""

    face: CadFace
    run: int
    w0: float
    w1: float
    seed_w: np.ndarray
    seed_o: np.ndarray
    iso: BSpline | None = None
    seed_d: np.ndarray | None = None


class PlaneCurve(Curve):
    """The curve a plane `axis` = `value` cuts from chosen faces, chained along +`order` axis.

    pieces : in order; breaks : (len(pieces) + 1,) t at which each piece starts and ends.
    """

    def __init__(self, axis: int, value: float, pieces: Sequence[_Piece],
                 breaks: np.ndarray) -> None:
        self.axis, self.value = axis, float(value)
        self.pieces, self.breaks = tuple(pieces), np.asarray(breaks, dtype=float)
        # Per piece, the densest solve so far (w, o, do/dw), which starts the next ones
        self._starts: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _split(self, t: np.ndarray):
        t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)
        k = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, len(self.pieces) - 1)
        for i, piece in enumerate(self.pieces):
            sel = np.flatnonzero(k == i)
            if sel.size:
                span = self.breaks[i + 1] - self.breaks[i]
                rate = (piece.w1 - piece.w0) / span
                yield i, sel, piece, piece.w0 + (t[sel] - self.breaks[i]) * rate, rate

    def _solve(self, i: int, piece: _Piece, w: np.ndarray, order: int) -> list[np.ndarray]:
        """The face partials to `order` (as Patch.partials) on the plane at running parameter
        values w : (n,) of piece i. Newton starts from the cubic Hermite interpolant of the
        densest solve so far (the seeds at first): after the arc table's 4097 points, one step
        that changes nothing at rounding level. The partials are combined in blocks of _BLOCK
        points, whose arrays the allocator keeps: fresh 4097-point ones cost as much in page
        faults as the arithmetic on them (the arc table: 16 -> 12 CPU-ms)."""
        if piece.iso is not None:
            return _iso_partials(piece, w, order)
        patch, run = piece.face.patch, piece.run
        if i in self._starts:
            start = _hermite(w, *self._starts[i])
        elif piece.seed_d is None:
            start = np.interp(w, piece.seed_w, piece.seed_o)
        else:
            start = _hermite(w, piece.seed_w, piece.seed_o, piece.seed_d)
        along, o, across = _on_plane(patch, run, self.axis, self.value, w, start, order)
        if across is None:
            across = patch.basis(1 - run, o, order)
        bases = (along, across) if run == 0 else (across, along)
        found = [np.empty((len(w), 3)) for _ in range(_N_PARTIALS[order])]
        for a in range(0, len(w), _BLOCK):
            b = slice(a, a + _BLOCK)
            block = patch.combine(*((first[b], basis[b]) for first, basis in bases), order)
            for dst, src in zip(found, block, strict=True):
                dst[b] = src
        if order and len(w) > max(_DENSE_START, len(self._starts.get(i, ((),))[0])):
            sw, so = (found[1], found[2]) if run == 0 else (found[2], found[1])
            keep = np.concatenate([[True], np.diff(w) > 0])
            if np.all(np.diff(w) >= 0) and keep.sum() > 1:
                slope = np.divide(-sw[:, self.axis], so[:, self.axis],
                                  out=np.zeros(len(w)), where=so[:, self.axis] != 0)
                self._starts[i] = (w[keep], o[keep], slope[keep])
        return found

    def _eval(self, t: np.ndarray, order: int):
        """At the curve points: the face partials to `order` in (w, o) order, i.e.
        [S, S_w, S_o, S_ww, S_wo, S_oo][:k], each (n, 3); dw/dt (n,); the face's normal sign
        (n,); and whether w is v (n,) bool."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        parts = [np.empty((len(t), 3)) for _ in range(_N_PARTIALS[order])]
        rate, sign, run_v = np.empty(len(t)), np.empty(len(t)), np.zeros(len(t), dtype=bool)
        for i, sel, piece, w, dwdt in self._split(t):
            found = self._solve(i, piece, w, order)
            perm = (0, 1, 2, 3, 4, 5) if piece.run == 0 else (0, 2, 1, 5, 4, 3)
            for dst, i in zip(parts, perm[: len(found)], strict=True):
                dst[sel] = found[i]
            rate[sel], sign[sel], run_v[sel] = dwdt, piece.face.sign, piece.run == 1
        return parts, rate, sign, run_v

    def points(self, t: np.ndarray) -> np.ndarray:
        return self._eval(t, 0)[0][0]

    def normals(self, t: np.ndarray) -> np.ndarray:
        (_, sw, so), _, sign, run_v = self._eval(t, 1)
        n = np.cross(sw, so) * np.where(run_v, -sign, sign)[:, None]  # Sv x Su = -(Su x Sv)
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Implicit differentiation of x_axis(w, o(w)) = value: o' = -x_w / x_o and
        o'' = -(x_ww + 2 x_wo o' + x_oo o'^2) / x_o, then the chain rule to t. On iso-lines of
        a patch that is not rational o' = o'' = 0: the line's own derivatives."""
        if all(p.iso is not None and p.iso.c.shape[1] == 9 for p in self.pieces):
            return self._iso_derivatives(t)
        (_, sw, so, sww, swo, soo), rate, _, _ = self._eval(t, 2)
        a = self.axis
        d1 = -sw[:, a] / so[:, a]
        d2 = -(sww[:, a] + 2 * swo[:, a] * d1 + soo[:, a] * d1**2) / so[:, a]
        cw = sw + so * d1[:, None]
        cww = sww + 2 * swo * d1[:, None] + soo * (d1**2)[:, None] + so * d2[:, None]
        return cw * rate[:, None], cww * (rate**2)[:, None]

    def _iso_derivatives(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        d1, d2 = np.empty((len(t), 3)), np.empty((len(t), 3))
        for _, sel, piece, w, rate in self._split(t):
            line = type(piece.iso).construct_fast(piece.iso.t, piece.iso.c[:, :3], piece.iso.k)
            w = np.clip(w, *(piece.face.patch.u_range, piece.face.patch.v_range)[piece.run])
            d1[sel], d2[sel] = line(w, 1) * rate, line(w, 2) * rate**2
        return d1, d2


def _plane_pieces(model: CadModel, chosen: Sequence[int], axis: int, value: float,
                  order: int, what: str, seed_at: float | None = None) -> PlaneCurve:
    """Cut the chosen faces with the plane axis = value and chain the pieces along +order;
    OpenCascade's cut, which only seeds the solve, at axis = seed_at (default: value)."""
    from OCP.BRep import BRep_Tool
    from OCP.Geom import Geom_Plane
    from OCP.GeomInt import GeomInt_IntSS
    from OCP.gp import gp_Dir, gp_Pln, gp_Pnt

    normal, origin = np.eye(3)[axis], np.eye(3)[axis] * (value if seed_at is None else seed_at)
    plane = Geom_Plane(gp_Pln(gp_Pnt(*origin), gp_Dir(*normal)))
    pieces = []
    for f in (model.faces[i] for i in chosen):
        if f.iso_runs[axis] is not None:
            pieces += _iso_piece(f, f.iso_runs[axis], axis, value)
            continue
        if f.whole or f.trim is not None:
            pieces += _contour_pieces(f, axis, value, value if seed_at is None else seed_at)
            continue
        # GeomInt_IntSS on the face's surface, then trimming by the face classifier, is ~100x
        # cheaper than a boolean section of the face. (Not IsDone: a face parallel to the
        # plane, say a wall; a real failure elsewhere shows as a gap when chaining.)
        in_uv = f.kind == "bspline"
        inter = GeomInt_IntSS(BRep_Tool.Surface_s(f.face), plane, 1e-7, True, in_uv, False)
        for i in range(1, inter.NbLines() + 1 if inter.IsDone() else 1):
            uv_line = inter.LineOnS1(i) if in_uv else None
            for ts, line in _inside_runs(f.face, inter.Line(i), uv_line, _bounds([f])):
                pts = np.array([(p.X(), p.Y(), p.Z()) for p in map(line.Value, ts)])
                # A B-spline face's patch keeps the face's parameters: its UV line starts the
                # projection within ~1e-7 of the answer (a few Newton steps, not ~15).
                uv = None if uv_line is None else np.array([uv_line.Value(t).Coord() for t in ts])
                pieces.append(_seed_piece(f, pts, uv))
    if not pieces:
        raise InputError(f"{what} misses the chosen faces", stage="part")
    chain = _chain(pieces, order, what)
    lengths = np.array([_length(p) for p in chain])
    breaks = np.concatenate([[0.0], np.cumsum(lengths) / lengths.sum()])
    breaks[-1] = 1.0
    return PlaneCurve(axis, value, [p for p, _ in chain], breaks)


def _iso_piece(face: CadFace, run: int, axis: int,
               value: float) -> list[tuple[_Piece, np.ndarray]]:
    """The whole iso-line the plane axis = value cuts from an untrimmed face along `run`
    (CadFace.iso_runs), found without OpenCascade: [] where the plane misses the face, else
    one piece and its seed points, as _seed_piece gives them."""
    patch = face.patch
    lo, hi = (patch.u_range, patch.v_range)[1 - run]
    across = patch._basis[1 - run]
    # The coordinate along the other parameter, on the face's first line along it: 1-D
    # homogeneous poles (n, 2) of (w x, w).
    line = patch._hpoles.take(0, axis=run)[:, [axis, 3]]
    x_lo, x_hi = _line_coordinate(across, line, lo)[0], _line_coordinate(across, line, hi)[0]
    # A plane through the face's edge may stand a rounding off its x(lo) or x(hi): the same
    # slack as CadSurface._cut gives the part's bounds.
    slack = 1e-9 * abs(x_hi - x_lo)
    if not min(x_lo, x_hi) - slack <= value <= max(x_lo, x_hi) + slack:
        return []
    value = float(np.clip(value, min(x_lo, x_hi), max(x_lo, x_hi)))
    o = _line_root(across, line, value, lo, hi)
    first, basis = across.local(np.array([o]), 2)
    block = np.moveaxis(patch._hpoles.take(first[0], axis=1 - run), 1 - run, 0)
    from scipy.interpolate import BSpline  # here: loading a part needs no scipy.interpolate

    poles = np.einsum("ka,ajc->jkc", np.stack(basis)[:, 0], block)  # (poles along w, 3, 4)
    weight = patch._hpoles[..., 3]
    if np.all(weight == weight.flat[0]):  # not rational: the points themselves, no quotient
        poles = poles[..., :3] / weight.flat[0]
    iso = BSpline(patch.knots[run], poles.reshape(len(poles), -1), patch.degree[run])
    w_lo, w_hi = (patch.u_range, patch.v_range)[run]
    seed_w = np.linspace(w_lo, w_hi, _SEEDS_PER_EDGE)
    piece = _Piece(face, run, w_lo, w_hi, seed_w, np.full(_SEEDS_PER_EDGE, o), iso)
    return [(piece, _iso_partials(piece, seed_w, 0)[0])]


def _line_coordinate(basis: KnotBasis, line: np.ndarray, o: float) -> tuple[float, float]:
    """A coordinate along a line of poles, (n, 2) homogeneous (w x, w) on `basis`, at o:
    its value and derivative."""
    first, (n, dn) = basis.local(np.array([o]), 1)
    a, da = n[0] @ line[first[0]], dn[0] @ line[first[0]]
    x = a[0] / a[1]
    return x, (da[0] - da[1] * x) / a[1]


def _line_root(basis: KnotBasis, line: np.ndarray, value: float, a: float, b: float) -> float:
    """Where in [a, b] the coordinate along a line of poles (_line_coordinate) is `value`:
    Newton from the chord, kept in a bracket that bisection shrinks where Newton leaves it.
    Without a sign change in [a, b] (a plane moved just inside a side, CadSurface._cut, is
    solved where it stands), the end nearer to the value."""
    x_a, x_b = _line_coordinate(basis, line, a)[0], _line_coordinate(basis, line, b)[0]
    if (x_a - value) * (x_b - value) > 0:
        return a if abs(x_a - value) <= abs(x_b - value) else b
    span = basis.knots[-basis.degree - 1] - basis.knots[basis.degree]
    o = a + (value - x_a) / (x_b - x_a) * (b - a) if x_b != x_a else a
    for _ in range(200):
        x, dx = _line_coordinate(basis, line, o)
        if (x - value) * (x_a - value) > 0:
            a = o
        else:
            b = o
        nxt = o - (x - value) / dx if dx != 0 else 0.5 * (a + b)
        if not a <= nxt <= b:
            nxt = 0.5 * (a + b)
        done = abs(nxt - o) <= 4e-16 * span
        o = nxt
        if done:
            break
    return o


def _iso_partials(piece: _Piece, w: np.ndarray, order: int) -> list[np.ndarray]:
    """The face partials to `order` (as Patch.partials) along an iso-line piece at w : (n,)."""
    run, patch = piece.run, piece.face.patch
    w = np.clip(np.asarray(w, dtype=float), *(patch.u_range, patch.v_range)[run])
    h = np.stack([piece.iso(w, nu) for nu in range(order + 1)], axis=1)
    h = h.reshape(len(w), order + 1, 3, -1)[:, :, : order + 1]  # (n, along, across, 4 or 3)
    if run == 1:
        h = h.transpose(0, 2, 1, 3)
    if h.shape[-1] == 4:
        return _partials_of(h, order)
    return [h[:, i, j] for i, j in _PARTIALS[: _N_PARTIALS[order]]]


def _on_plane(patch: Patch, run: int, axis: int, value: float, w: np.ndarray,
              start: np.ndarray, order: int):
    """Newton on the other parameter o at running parameter values w : (n,), from `start`
    (n,), so that coordinate `axis` of the patch is `value`: the w basis to `order` (as
    Patch.basis), o (n,), and the o basis to `order` where the start was already on the plane
    (every first step below 1e-15 of o's range, so o is the start: a solve from a piece's dense
    solve), else None. The w basis is evaluated once; each step needs only the plane's
    coordinate and the weight along o. A step below 1e-9 of o's range is the last: Newton's
    next would be below rounding (quadratic convergence)."""
    lo, hi = patch.v_range if run == 0 else patch.u_range
    along = patch.basis(run, w, order)
    fixed = (along[0], along[1][:, :1])
    o = np.clip(np.asarray(start, dtype=float), lo, hi)
    active = np.arange(len(o))
    for k in range(_NEWTON):
        full = patch.basis(1 - run, o[active], max(order, 1) if k == 0 else 1)
        across = (full[0], full[1][:, :2])
        part = (fixed[0][active], fixed[1][active])
        h = patch.homogeneous(*((part, across) if run == 0 else (across, part)),
                              columns=[axis, 3]).reshape(len(active), 2, 2)
        x = h[:, 0, 0] / h[:, 0, 1]
        g = x - value
        go = (h[:, 1, 0] - h[:, 1, 1] * x) / h[:, 0, 1]
        step = np.divide(g, go, out=np.zeros_like(g), where=go != 0)
        if k == 0 and np.all(np.abs(step) <= 1e-15 * (hi - lo)):
            return along, o, full
        o[active] = np.clip(o[active] - step, lo, hi)
        active = active[np.abs(step) > 1e-9 * (hi - lo)]
        if not len(active):
            break
    return along, o, None


def _hermite(x: np.ndarray, xs: np.ndarray, ys: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """The cubic Hermite interpolant of values ys and slopes ds at increasing xs, at x."""
    k = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
    h = xs[k + 1] - xs[k]
    s = np.clip((x - xs[k]) / h, 0.0, 1.0)
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * ys[k] + (s3 - 2 * s2 + s) * h * ds[k]
            + (-2 * s3 + 3 * s2) * ys[k + 1] + (s3 - s2) * h * ds[k + 1])


def _grid_axis(basis: KnotBasis, lo: float, hi: float) -> np.ndarray:
    """Parameters of the contouring grid along one patch parameter: every knot, each span cut
    in equal steps, at least _GRID_CELLS cells in all (a span holds at most a cubic's wiggle,
    so a few steps a span resolve where a plane crosses it)."""
    knots = np.unique(np.clip(basis.knots, lo, hi))
    spans = len(knots) - 1
    sub = max(1, min(math.ceil(_GRID_CELLS / spans), _GRID_MAX // spans))
    steps = knots[:-1, None] + np.diff(knots)[:, None] * (np.arange(sub) / sub)
    return np.append(steps.ravel(), hi)


def _contours(g: np.ndarray) -> list[tuple[list[tuple[int, int, int]], np.ndarray]]:
    """Marching squares: the zero contour of g (mu, mv) on the grid's nodes, as polylines of
    grid-edge crossings. Each polyline: its crossings (direction 0: between nodes (i, j) and
    (i + 1, j), 1: between (i, j) and (i, j + 1); i, j) and their fractions along the edge.
    A polyline that ends does so on the grid's boundary; closed loops come back to their
    first crossing. A saddle cell is split as its centre's sign says."""
    pos = g >= 0
    cross_u = pos[:-1] != pos[1:]   # (mu - 1, mv): edges along u
    cross_v = pos[:, :-1] != pos[:, 1:]  # (mu, mv - 1): edges along v
    with np.errstate(divide="ignore", invalid="ignore"):
        frac_u = np.where(cross_u, g[:-1] / (g[:-1] - g[1:]), 0.0)
        frac_v = np.where(cross_v, g[:, :-1] / (g[:, :-1] - g[:, 1:]), 0.0)
    # A cell's sides: bottom (0, i, j), top (0, i, j + 1), left (1, i, j), right (1, i + 1, j).
    sides = np.stack([cross_u[:, :-1], cross_u[:, 1:], cross_v[:-1], cross_v[1:]])
    links: dict[tuple[int, int, int], list[tuple[int, int, int]]] = {}

    def link(a: tuple[int, int, int], b: tuple[int, int, int]) -> None:
        links.setdefault(a, []).append(b)
        links.setdefault(b, []).append(a)

    for i, j in zip(*np.nonzero(sides.any(axis=0)), strict=True):
        i, j = int(i), int(j)
        names = ((0, i, j), (0, i, j + 1), (1, i, j), (1, i + 1, j))
        on = [names[k] for k in range(4) if sides[k, i, j]]
        if len(on) == 2:
            link(*on)
        elif len(on) == 4:
            centre = g[i:i + 2, j:j + 2].mean() >= 0
            if centre == pos[i, j]:  # the corners (i, j) and (i + 1, j + 1) join
                link(names[0], names[3])
                link(names[2], names[1])
            else:
                link(names[0], names[2])
                link(names[1], names[3])
    lines = []
    ends = [k for k, v in links.items() if len(v) == 1]
    seen: set[tuple[int, int, int]] = set()
    for first in ends + list(links):
        if first in seen:
            continue
        path, prev, node = [first], None, first
        seen.add(first)
        while True:
            nxt = [n for n in links[node] if n != prev and n not in seen]
            if not nxt:
                if len(path) > 2 and first in links[node] and prev != first:
                    path.append(first)  # a closed loop
                break
            prev, node = node, nxt[0]
            path.append(node)
            seen.add(node)
        fr = np.array([(frac_u if d == 0 else frac_v)[i, j] for d, i, j in path])
        lines.append((path, fr))
    return lines


@dataclass(frozen=True, eq=False)
class _Trim:
    """A trimmed B-spline face's boundary: every edge's curve on the face (pcurve, in the
    patch's own parameters, which a B-spline face keeps), sampled at `t` to `uv`, and the
    patch's points there (the exact trim, OpenCascade's classifier, decides what is on the face).
    surface: the face's own Geom surface, the patch's parametrisation (one OpenCascade call a
    point where the patch's numpy evaluation of a single point costs twenty times as much)."""

    surface: object
    curves: tuple
    t: tuple[np.ndarray, ...]
    uv: tuple[np.ndarray, ...]
    xyz: tuple[np.ndarray, ...]

    def crossings(self, axis: int, value: float, seed_at: float) -> list[np.ndarray]:
        """The (u, v) where the boundary crosses the plane axis = value: a sign change between
        samples across the plane at seed_at (the contour's), refined on the edge's own curve
        (brentq) to the patch point on the plane at value; where that plane is the boundary's
        own (an edge lying in it), the bracket's end nearer to it. Near an edge's extreme along
        axis the curve can cross the plane between two samples on one side of it: a segment
        whose ends lie within the samples' sagitta of the plane has its extreme solved on the
        curve, and where that passes the plane, both roots are added."""
        from scipy.optimize import brentq, minimize_scalar

        found = []
        for curve, t, xyz in zip(self.curves, self.t, self.xyz, strict=True):
            def f(s: float, curve=curve) -> float:
                return self.surface.Value(*curve.Value(s).Coord()).Coord()[axis] - value

            def root(a: float, b: float, fa: float, fb: float, curve=curve) -> None:
                if (fa < 0) != (fb < 0) and fa != 0 and fb != 0:
                    s = brentq(f, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)
                else:
                    s = a if abs(fa) <= abs(fb) else b
                found.append(np.array(curve.Value(s).Coord()))

            g = xyz[:, axis] - seed_at
            side = g >= 0
            for k in np.flatnonzero(side[:-1] != side[1:]):
                a, b = float(t[k]), float(t[k + 1])
                root(a, b, f(a), f(b))
            # The curve leaves a chord between samples by at most about the second difference
            # of its samples (a quarter of it, for a parabola); twice that is the margin.
            bend = np.abs(np.diff(g, 2)) if len(g) > 2 else np.zeros(1)
            bend = 2.0 * np.maximum(np.concatenate([bend[:1], bend]),
                                    np.concatenate([bend, bend[-1:]]))
            near = np.minimum(np.abs(g[:-1] - (value - seed_at)), np.abs(g[1:] - (value - seed_at)))
            for k in np.flatnonzero((side[:-1] == side[1:]) & (near <= bend)):
                a, b = float(t[k]), float(t[k + 1])
                fa, fb = f(a), f(b)
                if (fa < 0) != (fb < 0):
                    continue
                sign = 1.0 if fa > 0 else -1.0
                best = minimize_scalar(lambda s, sign=sign: sign * f(s), bounds=(a, b),
                                       method="bounded", options={"xatol": 1e-14})
                m, fm = float(best.x), f(float(best.x))
                if (fm < 0) != (fa < 0) and fm != 0 and a < m < b:
                    root(a, m, fa, fm)
                    root(m, b, fm, fb)
        return found


def _contour_pieces(face: CadFace, axis: int, value: float,
                    seed_at: float) -> list[tuple[_Piece, np.ndarray]]:
    """The pieces the plane axis = value cuts from a face that is its whole patch
    (CadFace.whole) or a trimmed B-spline face (CadFace.trim), found without OpenCascade's
    intersection: the plane's contour on the patch's grid (at seed_at) gives the curves and
    their seeds, their ends are solved exactly on the patch's sides or on the trim's edge
    curves, and the stretches between are kept where they lie inside the trim."""
    patch = face.patch
    gu, gv, grid = patch.contour_grid
    params = (gu, gv)
    box = np.array([patch.u_range, patch.v_range])
    scale = np.ptp(box, axis=1)
    # A plane through the face's own extreme (a side or a trim edge lying in the plane) meets
    # the grid's nodes or the edge's samples there at rounding level, either side: it is
    # contoured a little inside, and solved where it is.
    lo, hi = face.box[:, axis]
    seed_at = float(np.clip(seed_at, lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo)))
    trim = face.trim
    crossings = [] if trim is None else trim.crossings(axis, value, seed_at)
    out = []
    for path, frac in _contours(grid[..., axis] - seed_at):
        uv = np.empty((len(path), 2))
        for k, ((d, i, j), f) in enumerate(zip(path, frac, strict=True)):
            node = np.array([gu[i], gv[j]])
            nxt = (gu[i + 1], gv[j]) if d == 0 else (gu[i], gv[j + 1])
            uv[k] = node + f * (np.array(nxt) - node)
        closed = len(path) > 2 and path[0] == path[-1]
        ends = []
        for (d, i, j) in (path[0], path[-1]):
            if closed:
                ends.append(None)
                continue
            # An open contour ends on the grid's boundary: on the edge along u at v = gv[j] or
            # along v at u = gu[i], a side of the patch.
            along, fixed = d, (gv[j] if d == 0 else gu[i])
            k = i if d == 0 else j
            # The side is the patch's first or last line of poles along `along` (clamped).
            side = 0 if (j if d == 0 else i) == 0 else -1
            line = patch._hpoles.take(side, axis=1 - along)[:, [axis, 3]]
            root = _line_root(patch._basis[along], line, value, params[along][k],
                              params[along][k + 1])
            ends.append(np.array([root, fixed]) if d == 0 else np.array([fixed, root]))
        # Where the stretches along the polyline (positions: segment index + fraction) start
        # and end: its own ends and the trim's crossings nearest to it.
        last = len(uv) - 1.0
        cuts = [(0.0, ends[0]), (last, ends[1])]
        cell = max(np.diff(gu).max() / scale[0], np.diff(gv).max() / scale[1])
        for c in crossings:
            at, gap = _position_on(uv, c, scale)
            on_side = np.any(np.minimum(np.abs(c - box[:, 0]), np.abs(c - box[:, 1]))
                             <= 1e-9 * scale)
            # An edge along a side of the patch crosses the plane where the contour ends.
            if gap < 2.0 * cell and not (on_side and min(at, last - at) < 0.5):
                cuts.append((at, c))
        cuts.sort(key=lambda item: item[0])
        for (pa, ea), (pb, eb) in itertools.pairwise(cuts):
            if pb - pa < 1e-9:
                continue
            if trim is not None and not _on_face(face, np.array(
                    [_point_on(uv, pa + s * (pb - pa)) for s in (0.25, 0.5, 0.75)])):
                continue
            inner = uv[math.floor(pa) + 1: math.ceil(pb)]
            ea = _point_on(uv, pa) if ea is None else ea
            eb = _point_on(uv, pb) if eb is None else eb
            out.append(_solved_piece(face, axis, value, np.vstack([ea, inner, eb])))
    return out


def _on_face(face: CadFace, uv: np.ndarray) -> bool:
    """Whether the points uv (3, 2) of a stretch lie on the trimmed face, by OpenCascade's own
    classifier on the exact trim (a polygon of the edges' samples lies inside a hole by its
    sagitta, which a plane grazing the hole can fall in), the majority of the three: the
    classifier's ray misjudges a point level with a vertex (a circle's seam, at its extreme).
    Points on the boundary count in."""
    from OCP.BRepClass import BRepClass_FaceClassifier
    from OCP.gp import gp_Pnt2d
    from OCP.TopAbs import TopAbs_State

    states = [BRepClass_FaceClassifier(face.face, gp_Pnt2d(*map(float, q)), 1e-9).State()
              for q in uv]
    return sum(state != TopAbs_State.TopAbs_OUT for state in states) >= 2


def _position_on(poly: np.ndarray, q: np.ndarray, scale: np.ndarray) -> tuple[float, float]:
    """The position (segment index + fraction) of the point of polyline `poly` (k, 2) nearest
    to q (2,), and that distance, both in parameters scaled by `scale` (2,)."""
    a, b = poly[:-1] / scale, poly[1:] / scale
    d = b - a
    qs = q / scale
    f = np.clip(np.einsum("kd,kd->k", qs - a, d) / np.maximum(np.einsum("kd,kd->k", d, d),
                                                              1e-300), 0.0, 1.0)
    gaps = np.linalg.norm(a + f[:, None] * d - qs, axis=1)
    k = int(np.argmin(gaps))
    return k + float(f[k]), float(gaps[k])


def _point_on(poly: np.ndarray, at: float) -> np.ndarray:
    k = min(math.floor(at), len(poly) - 2)
    return poly[k] + (at - k) * (poly[k + 1] - poly[k])


def _solved_piece(face: CadFace, axis: int, value: float,
                  uv: np.ndarray) -> tuple[_Piece, np.ndarray]:
    """A piece from its exact ends and the contour's points between, uv (k, 2): the running
    parameter (strictly monotone, the larger share of its range) and the seeds solved on the
    plane with their slopes do/dw (implicit differentiation), which start later solves."""
    patch = face.patch
    ranges = np.array([patch.u_range, patch.v_range])
    total = np.abs(uv[-1] - uv[0])
    spans = total / np.ptp(ranges, axis=1)
    # The contour's points between the exact ends stand off the curve by the grid's
    # interpolation error: on a stretch a cell or two long, back steps of that size are not
    # the curve turning back.
    travel = np.abs(np.diff(uv, axis=0)).sum(axis=0)
    monotone = [bool(spans[i] > 0 and travel[i] <= total[i] * (1 + _TURN_SLACK)) for i in (0, 1)]
    candidates = [i for i in (0, 1) if monotone[i]]
    if not candidates:
        raise InputError(f"face {face.index}: a section turns back in both face parameters; "
                         "this face cannot be scanned in planes x = const", stage="part")
    run = max(candidates, key=lambda i: spans[i])
    if uv[-1, run] < uv[0, run]:
        uv = uv[::-1]
    w, o = uv[:, run], uv[:, 1 - run]
    inner = np.concatenate([[True], (w[1:-1] > w[0]) & (w[1:-1] < w[-1]), [True]])
    w, o = w[inner], o[inner]
    keep = np.concatenate([[True], np.diff(w) > 0])
    keep[-1] = True
    w, o = w[keep], o[keep]
    along, o, across = _on_plane(patch, run, axis, value, w, o, 1)
    if across is None:
        across = patch.basis(1 - run, o, 1)
    s, sa, so = patch.combine(*((along, across) if run == 0 else (across, along)), 1)
    if run == 1:
        sa, so = so, sa
    slope = np.divide(-sa[:, axis], so[:, axis], out=np.zeros(len(w)), where=so[:, axis] != 0)
    piece = _Piece(face, run, float(w[0]), float(w[-1]), w, o, seed_d=slope)
    return piece, s


def _inside_runs(face, line, uv_line, box: np.ndarray):
    """The parameter stretches of an intersection line that lie on the trimmed face, each as
    (_SEEDS_PER_EDGE,) parameters, ends found by bisection on the face classifier.

    uv_line : the line in the face's UV space (B-spline faces); None: the 3-D points are
    projected to the face's surface (GeomInt's UV lines on analytic faces are not always in step
    with the 3-D ones, and the 3-D classifier misjudges periodic surfaces), a periodic
    parameter wrapped into the face's UV bounds. Points on the boundary count as inside.
    box : the face's bounds (2, 3), which limit an unbounded line.
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepClass import BRepClass_FaceClassifier
    from OCP.BRepTools import BRepTools
    from OCP.gp import gp_Pnt2d
    from OCP.ShapeAnalysis import ShapeAnalysis_Surface
    from OCP.TopAbs import TopAbs_State

    if uv_line is not None:
        uv_at = uv_line.Value
    else:
        surface = BRep_Tool.Surface_s(face)
        projector = ShapeAnalysis_Surface(surface)
        u0, _, v0, _ = BRepTools.UVBounds_s(face)

        def uv_at(t: float):
            uv = projector.ValueOfUV(line.Value(t), 1e-9)
            u, v = uv.X(), uv.Y()
            if surface.IsUPeriodic():
                u = u0 + (u - u0) % surface.UPeriod()
            if surface.IsVPeriodic():
                v = v0 + (v - v0) % surface.VPeriod()
            return gp_Pnt2d(u, v)

    def inside(t: float) -> bool:
        state = BRepClass_FaceClassifier(face, uv_at(t), 1e-9).State()
        return state != TopAbs_State.TopAbs_OUT

    first, last = line.FirstParameter(), line.LastParameter()
    if not (math.isfinite(first) and math.isfinite(last) and abs(last - first) < 1e50):
        first, last = _within_box(line, box)
    t = np.linspace(first, last, 4 * _SEEDS_PER_EDGE)
    flags = np.array([inside(x) for x in t])
    edges = np.flatnonzero(np.diff(flags.astype(int)))
    bounds = []
    for k in edges:  # a boundary crossing between samples k and k + 1
        a, b = t[k], t[k + 1]
        for _ in range(40):
            mid = 0.5 * (a + b)
            a, b = (mid, b) if inside(mid) == flags[k] else (a, mid)
        bounds.append(0.5 * (a + b))
    cuts = [t[0], *bounds, t[-1]]
    runs = []
    for lo, hi in itertools.pairwise(cuts):
        if hi > lo and inside(0.5 * (lo + hi)):
            runs.append((np.linspace(lo, hi, _SEEDS_PER_EDGE), line))
    return runs


def _within_box(line, box: np.ndarray) -> tuple[float, float]:
    """The parameter range of an unbounded straight line (a plane cut through a plane face)
    inside the box (2, 3), slightly enlarged."""
    p0 = np.array(line.Value(0.0).Coord())
    d = np.array(line.Value(1.0).Coord()) - p0
    lo, hi = box[0] - 1e-6, box[1] + 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo - p0) / d, (hi - p0) / d
    near = np.where(d != 0, np.minimum(ta, tb), -np.inf)
    far = np.where(d != 0, np.maximum(ta, tb), np.inf)
    return float(near.max()), float(far.min())


def _seed_piece(face: CadFace, pts: np.ndarray,
                start: np.ndarray | None = None) -> tuple[_Piece, np.ndarray]:
    """A piece from 3-D samples of a section edge: project them to (u, v) (from `start`, their
    approximate (u, v), where known), pick the running parameter (strictly monotone, largest
    share of its range), snap its ends to the face edge."""
    patch = face.patch
    uv = np.stack(patch.closest_params(pts, start), axis=1)
    ranges = [patch.u_range, patch.v_range]
    spans = [abs(uv[-1, i] - uv[0, i]) / (r[1] - r[0]) for i, r in enumerate(ranges)]
    # Non-strict: samples at a clipped end may project onto the same boundary value.
    monotone = [bool(spans[i] > 0 and (np.all(np.diff(uv[:, i]) >= 0)
                                       or np.all(np.diff(uv[:, i]) <= 0))) for i in (0, 1)]
    candidates = [i for i in (0, 1) if monotone[i]]
    if not candidates:
        raise InputError(f"face {face.index}: a section turns back in both face parameters; "
                         "this face cannot be scanned in planes x = const", stage="part")
    run = max(candidates, key=lambda i: spans[i])
    lo, hi = ranges[run]
    w = uv[:, run].copy()
    tol = 1e-6 * (hi - lo)
    w[np.abs(w - lo) < tol] = lo
    w[np.abs(w - hi) < tol] = hi
    order = np.argsort(w)
    piece = _Piece(face, run, float(w[0]), float(w[-1]), w[order], uv[order, 1 - run])
    return piece, pts


def _chain(pieces: list[tuple[_Piece, np.ndarray]], order: int,
           what: str) -> list[tuple[_Piece, np.ndarray]]:
    """Chain the pieces end to start into runs, each from its lowest end along `order`, and the
    runs in +order. Runs apart (a hole in a face, faces left out) follow each other, so the gap
    takes no parameter range, as in a mesh part's section; runs that overlap along `order` (a
    fold, faces above one another) or close into a loop (a whole solid) are refused."""
    left, runs = list(pieces), []
    while left:
        ends = [(p[1][0, order], i, False) for i, p in enumerate(left)] + \
               [(p[1][-1, order], i, True) for i, p in enumerate(left)]
        _, first, flip = min(ends)
        run = [_orient(left.pop(first), flip)]
        while left:
            tail = run[-1][1][-1]
            gap, i = min((min(np.linalg.norm(p[1][0] - tail), np.linalg.norm(p[1][-1] - tail)), i)
                         for i, p in enumerate(left))
            if gap > _JOIN_TOL:
                break
            nxt = left.pop(i)
            run.append(_orient(nxt, bool(np.linalg.norm(nxt[1][-1] - tail)
                                         < np.linalg.norm(nxt[1][0] - tail))))
        # A lone piece a join tolerance long (a plane grazing a face's end) starts and ends
        # that close without closing a loop.
        if np.linalg.norm(run[0][1][0] - run[-1][1][-1]) < _JOIN_TOL and (
                len(run) > 1 or _length(run[0]) > 2.0 * _JOIN_TOL):
            raise InputError(f"{what} cuts the chosen faces in a closed loop (a whole solid?); "
                             "choose the scanned faces with --faces", stage="part")
        runs.append(run)
    for a, b in itertools.pairwise(runs):
        if a[-1][1][-1, order] > b[0][1][0, order] + _JOIN_TOL:
            raise InputError(f"{what} cuts the chosen faces in pieces that overlap along "
                             f"{'xyz'[order]} (a fold, or faces above one another); choose "
                             "faces with --faces", stage="part")
    return [p for run in runs for p in run]


def _orient(item: tuple[_Piece, np.ndarray], flip: bool) -> tuple[_Piece, np.ndarray]:
    piece, pts = item
    if not flip:
        return piece, pts
    rev = dataclasses.replace(piece, w0=piece.w1, w1=piece.w0)
    return rev, pts[::-1]


def _length(item: tuple[_Piece, np.ndarray]) -> float:
    return float(np.linalg.norm(np.diff(item[1], axis=0), axis=1).sum())


# --- the surface ----------------------------------------------------------------------------


class CadSurface(Surface):
    """The chosen faces of a STEP/IGES part (see the module docstring)."""

    def __init__(self, model: CadModel, chosen: Sequence[int]) -> None:
        self.model = model
        self.chosen = tuple(chosen)
        self.name = model.path.stem
        self.source = str(model.path)
        self.unit = model.unit
        self._faces = [model.faces[i] for i in self.chosen]

    @property
    def faces(self) -> str:  # type: ignore[override]
        """The chosen faces' indices: what `up` or `all` chose, held for a reload."""
        return ",".join(map(str, self.chosen))

    @classmethod
    def from_file(cls, path: str | os.PathLike[str], faces: str = "up") -> CadSurface:
        model = read_cad(path)
        return cls(model, parse_faces(faces, model))

    @cached_property
    def _bounds(self) -> np.ndarray:
        b = _bounds(self._faces)
        b.flags.writeable = False
        return b

    @property
    def bounds(self) -> np.ndarray:
        return self._bounds

    def sweep_range(self) -> tuple[float, float]:
        return float(self.bounds[0, 0]), float(self.bounds[1, 0])

    def _cut(self, axis: int, value: float, order: int, what: str) -> PlaneCurve:
        lo, hi = self.bounds[0, axis], self.bounds[1, axis]
        span = hi - lo
        if not lo - 1e-9 * span <= value <= hi + 1e-9 * span:
            raise InputError(f"part '{self.name}': {what} lies outside the part "
                             f"({lo:.6g} .. {hi:.6g} m)", stage="part")
        # OpenCascade only seeds the curve, the exact solve runs at `value` itself; a plane
        # just inside a boundary edge (closer than its 1e-7 m confusion) may find nothing, so
        # a plane that misses is retried further inside.
        inset = max(1e-6 * span, 1e-6)
        try:
            curve = _plane_pieces(self.model, self.chosen, axis, value, order, what)
        except InputError:
            moved = float(np.clip(value, lo + inset, hi - inset))
            if moved == value:
                raise
            curve = _plane_pieces(self.model, self.chosen, axis, value, order, what, moved)
        return PlaneCurve(axis, value, curve.pieces, curve.breaks)

    def section(self, x: float) -> Curve:
        return self._cut(0, float(x), 1, f"the plane x = {float(x):.6g} m")

    def spine(self) -> Curve:
        """The plane y = the middle of the chosen faces' Y extent, along +X."""
        y = float(self.bounds[:, 1].mean())
        return self._cut(1, y, 0, f"the plane y = {y:.6g} m")

    def _closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """points : (n, 3) -> distance (n,) to the nearest chosen face's patch (its UV box;
        inner trims are ignored) and the unit normal (n, 3) there, oriented as the face."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        best, normal = np.full(len(pts), np.inf), np.full((len(pts), 3), np.nan)
        for f in self._faces:
            s, su, sv = f.patch.partials(*f.patch.closest_params(pts), order=1)
            d = np.linalg.norm(s - pts, axis=1)
            closer = d < best
            n = f.sign * np.cross(su[closer], sv[closer])
            best[closer], normal[closer] = d[closer], n / np.linalg.norm(n, axis=1, keepdims=True)
        return best, normal

    def distance(self, points: np.ndarray) -> np.ndarray:
        return self._closest(points)[0]

    def normals_at(self, points: np.ndarray) -> np.ndarray:
        return self._closest(points)[1]

    @cached_property
    def _mesh(self):
        import trimesh

        vertices, faces = triangulate(self.model.shape)
        return trimesh.Trimesh(vertices, faces, process=True)

    def to_mesh(self):
        """The whole shape (every face, not only the chosen ones) meshed to ~0.05 mm."""
        return self._mesh.copy()

    @cached_property
    def sha256(self) -> str:
        """Hash of the chosen faces' NURBS data, orientation and boundaries: two faces of one
        patch trimmed differently (a hole drilled elsewhere) are different parts, and a plan of
        one must not pass for the other's."""
        import hashlib

        h = hashlib.sha256()
        for f in self._faces:
            h.update(np.array([f.index, f.sign, *f.patch.degree], dtype="<f8").tobytes())
            for a in (f.patch._hpoles, *f.patch.knots):
                h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
            for curve in f._edge_curves():
                uv = [curve.Value(t).Coord() for t in
                      np.linspace(curve.FirstParameter(), curve.LastParameter(), 9)]
                h.update(np.asarray(uv, dtype="<f8").tobytes())
        return h.hexdigest()


def triangulate(shape, deflection: float = _MESH_DEFLECTION) -> tuple[np.ndarray, np.ndarray]:
    """BRepMesh_IncrementalMesh of `shape` -> vertices (n, 3) m, faces (k, 3) outward."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    BRepMesh_IncrementalMesh(shape, deflection, False, 0.2, True)
    vertices, faces, offset = [], [], 0
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        face = TopoDS.Face(explorer.Current())
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        explorer.Next()
        if tri is None:
            continue
        trsf = loc.Transformation()
        v = np.array([(p.X(), p.Y(), p.Z()) for p in
                      (tri.Node(i).Transformed(trsf) for i in range(1, tri.NbNodes() + 1))])
        f = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)]) - 1
        if face.Orientation() == TopAbs_REVERSED:
            f = f[:, ::-1]
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    if not faces:
        raise InputError("the part could not be meshed", stage="part")
    return np.concatenate(vertices), np.concatenate(faces)


def write_cad(shape, path: str | os.PathLike[str], unit: str = "mm") -> Path:
    """Write a shape given in metres as STEP (.step/.stp) or IGES (.iges/.igs) in `unit`,
    atomically (written beside, then renamed)."""
    occ()
    import tempfile

    path = Path(path)
    if unit not in ("mm", "m"):
        raise InputError(f"unit must be mm or m, got {unit!r}", stage="part")
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp) / f"part{path.suffix}"
        if path.suffix.lower() in (".step", ".stp"):
            from OCP.Interface import Interface_Static
            from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

            writer = STEPControl_Writer()
            writer.Model().SetLocalLengthUnit(1000.0)  # the shape is in metres
            Interface_Static.SetCVal_s("write.step.unit", unit.upper())
            writer.Transfer(shape, STEPControl_AsIs)
            ok = writer.Write(str(scratch))
        else:
            from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
            from OCP.gp import gp_Trsf
            from OCP.IGESControl import IGESControl_Writer

            # The IGES writer takes shapes in millimetres whatever unit it writes.
            scale = gp_Trsf()
            scale.SetScaleFactor(1000.0)
            writer = IGESControl_Writer(unit.upper(), 1)
            writer.AddShape(BRepBuilderAPI_Transform(shape, scale, True).Shape())
            writer.ComputeModel()
            ok = writer.Write(str(scratch))
        if not ok or (hasattr(ok, "name") and ok.name != "IFSelect_RetDone"):
            raise InputError(f"OpenCascade could not write {path.name}", stage="part")
        return atomic_write_bytes(path, scratch.read_bytes())
