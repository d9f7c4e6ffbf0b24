"""Write the built-in B-spline parts as STEP (or IGES) files, exactly.

Run `python -m twin_parts.export_step --out DIR [--unit mm|m] [--format step|iges] [--sheet]
[--split-v 0.5] [NAME ...]` (default: every built-in part, STEP in millimetres, as solids).

The scanned face is the part's own B-spline surface, rebuilt as a Geom_BSplineSurface from the
JSON control net: same degrees, the distinct knots with their multiplicities (the JSON stores the
full clamped knot vectors, so an end knot has multiplicity degree + 1), no weights. Two layouts:

- solid (default): that face swept 10 mm down (BRepPrimAPI_MakePrism), a closed solid whose top
  is the exact surface facing +Z, its bottom a translated copy facing -Z and four ruled walls.
  This is what a CAD system exports, and it exercises the "faces facing the scanning side" choice.
- sheet (`--sheet`): the scanned face alone, oriented +Z.

`--split-v` cuts the scanned face at the given v parameters into several faces that keep the
original parametrisation (Geom_BSplineSurface.Segment), sewn into one sheet or swept and fused
into one solid: a multi-face part whose sections must cross the face boundaries seamlessly.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from twin.parts.bspline import BSplineSurface
from twin.parts.builtin import builtin_names, load_builtin
from twin.parts.cad import occ, write_cad

DEPTH = 0.01


def knots_and_mults(knots: np.ndarray):
    """A full knot vector -> (Array1_double distinct knots, Array1_int multiplicities)."""
    from OCP.collections import Array1_double, Array1_int

    values, mults = np.unique(np.asarray(knots, dtype=float), return_counts=True)
    k, m = Array1_double(1, len(values)), Array1_int(1, len(values))
    for i, (value, mult) in enumerate(zip(values, mults, strict=True), start=1):
        k.SetValue(i, float(value))
        m.SetValue(i, int(mult))
    return k, m


def bspline_surface(part: BSplineSurface):
    """The part's surface as an OpenCascade Geom_BSplineSurface (same poles, knots, degrees)."""
    occ()
    from OCP.collections import Array2_gp_Pnt
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt

    net = part.control_net
    poles = Array2_gp_Pnt(1, net.shape[0], 1, net.shape[1])
    for (i, j), _ in np.ndenumerate(net[:, :, 0]):
        poles.SetValue(i + 1, j + 1, gp_Pnt(*map(float, net[i, j])))
    uk, um = knots_and_mults(part.knots_u)
    vk, vm = knots_and_mults(part.knots_v)
    return Geom_BSplineSurface(poles, uk, vk, um, vm, part.degree[0], part.degree[1])


def part_shape(part: BSplineSurface, *, solid: bool = True, split_v: Sequence[float] = ()):
    """The part as a TopoDS_Shape in metres: a solid or a sheet of one or more faces."""
    occ()
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_Sewing
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Vec

    (u0, u1), (v0, v1) = part.u_range, part.v_range
    cuts = [v0, *sorted(float(v) for v in split_v if v0 < v < v1), v1]
    faces = []
    for a, b in itertools.pairwise(cuts):
        piece = bspline_surface(part)
        if len(cuts) > 2:
            piece.Segment(u0, u1, a, b)
        faces.append(BRepBuilderAPI_MakeFace(piece, 1e-7).Face())
    if len(faces) == 1:
        sheet = faces[0]
    else:
        sewing = BRepBuilderAPI_Sewing(1e-7)
        for f in faces:
            sewing.Add(f)
        sewing.Perform()
        sheet = sewing.SewedShape()
    if not solid:
        return sheet
    prism = BRepPrimAPI_MakePrism(sheet, gp_Vec(0.0, 0.0, -DEPTH)).Shape()
    return prism if len(faces) == 1 else _fuse_solids(prism)


def _fuse_solids(shape):
    """The prism of a sheet of n faces is n solids sharing walls: fuse them into one solid
    (the top keeps its n faces; OpenCascade's fuse does not merge faces)."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Fuse
    from OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as ShapeMap
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp

    solids = ShapeMap()
    TopExp.MapShapes_s(shape, TopAbs_SOLID, solids)
    fused = solids.FindKey(1)
    for i in range(2, solids.Size() + 1):
        fused = BRepAlgoAPI_Fuse(fused, solids.FindKey(i)).Shape()
    return fused


def general_face_shapes() -> dict[str, object]:
    """Parts whose scanned faces take the general plane cut (twin.parts.cad: planes x = const
    are not iso-lines), in metres, by kind: "turned" the default part's surface as a sheet
    turned 30 deg about Z and trimmed to an X-aligned box (a trimmed face whose sweep ends are
    trim edges), "turned-wavy" the same of the 400 x 300 mm wavy sheet (a second size, other
    knots), "notched" the default solid with a corner cut out (a trim edge across the face),
    "drilled" the default solid with a 30 mm hole, "cylinder" a half cylinder about X (an
    analytic face, GeomConvert's rational form), "bent" the wavy sheet with its inner rows bent
    along Y by up to 20 mm (x not linear in the parameters, so a plane's curve in them is not a
    line; its ends stay planes x = const)."""
    import math
    from types import SimpleNamespace

    from OCP.BRepAlgoAPI import BRepAlgoAPI_Common, BRepAlgoAPI_Cut
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax1, gp_Ax2, gp_Dir, gp_Pnt, gp_Trsf

    from twin.parts.synthetic import wavy_sheet

    occ()

    def turned(part: BSplineSurface, half: tuple[float, float]):
        spin = gp_Trsf()
        spin.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), math.radians(30.0))
        sheet = BRepBuilderAPI_Transform(part_shape(part, solid=False), spin, True).Shape()
        box = BRepPrimAPI_MakeBox(gp_Pnt(-half[0], -half[1], -0.2), 2 * half[0], 2 * half[1],
                                  0.4).Shape()
        return BRepAlgoAPI_Common(sheet, box).Shape()

    def bent():
        from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace

        part = wavy_sheet((400.0, 300.0))
        net = np.array(part.control_net)
        i = np.linspace(0.0, 1.0, net.shape[0])[:, None]
        j = np.linspace(-1.0, 1.0, net.shape[1])[None, :]
        net[..., 0] += 0.02 * np.sin(np.pi * i) * j**2
        # BSplineSurface refuses a net whose rows leave their planes x = const; the writer
        # needs only the net, knots and degrees.
        surface = bspline_surface(SimpleNamespace(control_net=net, knots_u=part.knots_u,
                                                  knots_v=part.knots_v, degree=part.degree))
        return BRepBuilderAPI_MakeFace(surface, 1e-7).Face()

    default = load_builtin("freeform-500x250")
    solid = part_shape(default)
    drill = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0.05, 0.02, -0.1), gp_Dir(0, 0, 1)), 0.03,
                                     0.3).Shape()
    corner = BRepPrimAPI_MakeBox(gp_Pnt(0.15, 0.06, -0.1), 0.2, 0.2, 0.3).Shape()
    axis = gp_Ax2(gp_Pnt(-0.2, 0.0, 0.0), gp_Dir(1.0, 0.0, 0.0), gp_Dir(0.0, 1.0, 0.0))
    return {"turned": turned(default, (0.2, 0.1)),
            "turned-wavy": turned(wavy_sheet((400.0, 300.0)), (0.15, 0.1)),
            "notched": BRepAlgoAPI_Cut(solid, corner).Shape(),
            "drilled": BRepAlgoAPI_Cut(solid, drill).Shape(),
            "cylinder": BRepPrimAPI_MakeCylinder(axis, 0.1, 0.4, math.pi).Shape(),
            "bent": bent()}


def export(name: str, out: Path, *, unit: str = "mm", fmt: str = "step", solid: bool = True,
           split_v: Sequence[float] = ()) -> Path:
    """Write built-in part `name` to out/<name>.<step|igs> and return the path."""
    suffix = {"step": ".step", "iges": ".igs"}[fmt]
    shape = part_shape(load_builtin(name), solid=solid, split_v=split_v)
    return write_cad(shape, out / f"{name}{suffix}", unit=unit)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="export_step", description=__doc__.split("\n")[0])
    parser.add_argument("names", nargs="*", help="built-in parts (default: all)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--unit", choices=("mm", "m"), default="mm", help="unit in the file")
    parser.add_argument("--format", choices=("step", "iges"), default="step")
    parser.add_argument("--sheet", action="store_true", help="the scanned face(s) only")
    parser.add_argument("--split-v", type=float, action="append", default=[],
                        help="split the scanned face at this v (repeatable)")
    args = parser.parse_args(argv)
    for name in args.names or builtin_names():
        path = export(name, args.out, unit=args.unit, fmt=args.format, solid=not args.sheet,
                      split_v=args.split_v)
        print(f"{path} ({path.stat().st_size // 1024} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
