"""DIR/view.html: one run of `twin simulate` in 3D, a self-contained page that works offline.

Everything is drawn in the robot base frame, mm (the robot stands at the origin; the part, its
table and the path where the cell put them, through `cell.base_T_part`):

- the part's mesh (reduced to at most MAX_FACES triangles, as in report.html), its table and a
  cell file's obstacles;
- the laser frame's path as flown (trajectory samples, at most MAX_PATH_SAMPLES): scan strokes
  solid, transits dashed, a cone every CONE_SPACING along each segment pointing the way it runs;
- the robot at ROBOT_POSES reachable samples spread over the cycle, as segments joining its
  URDF link frames (its own forward kinematics, twin.robot.links), the laser frame at the end;
- report.json's unreachable poses and runs of samples, collisions, and uncovered regions (box
  and centroid), each hoverable with its reason, cause or area;
- the robot base frame's and the part frame's axes (x red, y green, z blue) and a scale bar.

plotly.js is embedded once (~4.8 MB); the figure is built here as plotly's JSON, so the page's
own script only draws it. When it has, it sets `data-viewer="ready"` and `data-traces` (the
traces' names) on <body>; an uncaught error sets `data-js-error`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..fileio import atomic_write_text

if TYPE_CHECKING:
    from ..model import Plan
    from ..parts.surface import Surface
    from ..robot.cell import Cell
    from ..robot.motion import Trajectory

VIEW = "view.html"
MAX_FACES = 10_000
MAX_PATH_SAMPLES = 6_000
ROBOT_POSES = 5
CONE_SPACING = 0.1  # m along a segment
CONE_MM = 40.0  # drawn length of a direction cone
AXIS_MM = 150.0
SCALE_MM = 100.0
# Colours: strokes as report.html draws them, problems in warm colours.
STROKE, TRANSIT, ROBOT, UNREACHABLE, COLLISION, UNCOVERED = (
    "#dd6622", "#3366cc", "#444444", "#d62728", "#9467bd", "#e377c2")
AXIS_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")


def _mm(points: np.ndarray) -> list[list[float]]:
    """(n, 3) m -> rows of mm rounded to 0.1 mm (the page's size, not its precision, matters:
    a tenth of a millimetre is far below what a screen shows of a metre-wide cell)."""
    return np.round(np.asarray(points, float) * 1e3, 1).tolist()


def _columns(points: list[list[float] | None]) -> dict[str, list[float | None]]:
    """Rows of xyz, None for a break between lines -> plotly's x, y and z lists."""
    return {axis: [None if p is None else p[k] for p in points]
            for k, axis in enumerate("xyz")}


def _moved(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(n, 3) points through the rigid transform T (4, 4)."""
    points = np.asarray(points, float).reshape(-1, 3)
    return points @ T[:3, :3].T + T[:3, 3]


def _broken(runs: list[np.ndarray]) -> list[list[float] | None]:
    """Polylines (each (k, 3) m) as one list of mm rows, None between them."""
    out: list[list[float] | None] = []
    for run in runs:
        if len(run):
            out += [*_mm(run), None]
    return out


def part_trace(surface: Surface, cell: Cell) -> dict[str, Any]:
    from ..matrix.report_html import decimate_mesh

    mesh = surface.mesh_arrays()
    v, f = decimate_mesh(mesh.vertices, mesh.faces, MAX_FACES)
    xyz = _columns(_mm(_moved(cell.base_T_part, v)))
    return {"type": "mesh3d", "name": f"part ({len(f)} triangles shown)", **xyz,
            "i": f[:, 0].tolist(), "j": f[:, 1].tolist(), "k": f[:, 2].tolist(),
            "color": "#c8c8d4", "flatshading": True, "hoverinfo": "skip", "showlegend": True}


def box_trace(name: str, base_T: np.ndarray, size: np.ndarray, colour: str,
              opacity: float) -> dict[str, Any]:
    """A box of edges `size` (3,) m centred at base_T (4, 4), as a mesh3d trace."""
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    v = _moved(base_T, corners * np.asarray(size))
    # The box's 12 triangles over its corners numbered by (x, y, z) bits.
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    i, j, k = (list(c) for c in zip(*faces, strict=True))
    return {"type": "mesh3d", "name": name, **_columns(_mm(v)), "i": i, "j": j, "k": k,
            "color": colour, "opacity": opacity, "hoverinfo": "name", "showlegend": True}


def table_trace(cell: Cell) -> dict[str, Any]:
    return box_trace("table", cell.base_T_table, cell.table_size, "#a08c6e", 0.25)


def obstacle_traces(cell: Cell) -> list[dict[str, Any]]:
    """A cell file's obstacles: boxes as boxes, meshes as their triangles."""
    from ..matrix.report_html import decimate_mesh

    out = []
    for o in cell.obstacles:
        if o.size is not None:
            out.append(box_trace(f"obstacle {o.name}", o.base_T, o.size, "#b05a4a", 0.5))
            continue
        v, f = decimate_mesh(o.vertices, o.faces, MAX_FACES)
        out.append({"type": "mesh3d", "name": f"obstacle {o.name}",
                    **_columns(_mm(_moved(o.base_T, v))), "i": f[:, 0].tolist(),
                    "j": f[:, 1].tolist(), "k": f[:, 2].tolist(), "color": "#b05a4a",
                    "opacity": 0.5, "hoverinfo": "name", "showlegend": True})
    return out


def _path_indices(trajectory: Trajectory) -> np.ndarray:
    """At most about MAX_PATH_SAMPLES sample indices, every segment's first and last kept."""
    n = len(trajectory.t)
    step = max(1, math.ceil(n / MAX_PATH_SAMPLES))
    seg = np.asarray(trajectory.segment)
    ends = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]] | np.r_[seg[1:] != seg[:-1], True])
    return np.union1d(np.arange(0, n, step), ends)


def path_traces(trajectory: Trajectory, cell: Cell) -> list[dict[str, Any]]:
    """The laser frame's path as flown: a line per kind, broken between segments, and cones
    pointing along each segment."""
    keep = _path_indices(trajectory)
    xyz = _moved(cell.base_T_part, np.asarray(trajectory.tcp)[:, :3])
    seg, kind = np.asarray(trajectory.segment), np.asarray(trajectory.kind)
    traces = []
    for name, colour, dash, label in (("scan", STROKE, "solid", "scan strokes"),
                                      ("transit", TRANSIT, "dash", "transits")):
        mine = list(dict.fromkeys(seg[kind == name].tolist()))  # segments in path order
        runs = [xyz[keep[seg[keep] == s]] for s in mine]
        traces.append({"type": "scatter3d", "mode": "lines", "name": f"{label} ({len(mine)})",
                       **_columns(_broken(runs)), "hoverinfo": "name",
                       "line": {"color": colour, "width": 5 if name == "scan" else 3,
                                "dash": dash}})
        tips, ways = _cones([xyz[seg == s] for s in mine])
        if len(tips):
            traces.append({"type": "cone", "name": f"direction of the {label}",
                           **_columns(_mm(tips)),
                           **dict(zip("uvw", np.round(ways * CONE_MM, 2).T.tolist(),
                                      strict=True)),
                           "anchor": "tip", "sizemode": "raw", "sizeref": 1,
                           "colorscale": [[0, colour], [1, colour]], "showscale": False,
                           "showlegend": True, "hoverinfo": "name"})
    return traces


def _cones(runs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Points every CONE_SPACING along each polyline (its middle for a shorter one) and the
    unit direction there -> (k, 3) m, (k, 3)."""
    tips, ways = [], []
    for run in runs:
        step = np.linalg.norm(np.diff(run, axis=0), axis=1)
        if len(step) == 0 or step.sum() <= 0:
            continue
        s = np.r_[0.0, np.cumsum(step)]
        count = max(1, int(s[-1] // CONE_SPACING))
        for at in (np.arange(count) + 0.5) * s[-1] / count:
            k = min(int(np.searchsorted(s, at, side="right")) - 1, len(step) - 1)
            while step[k] <= 0:  # a standstill: the nearest move before it
                k -= 1
            w = (at - s[k]) / step[k]
            tips.append(run[k] + min(max(w, 0.0), 1.0) * (run[k + 1] - run[k]))
            ways.append((run[k + 1] - run[k]) / step[k])
    return np.reshape(tips, (-1, 3)), np.reshape(ways, (-1, 3))


def robot_pose_samples(trajectory: Trajectory, count: int = ROBOT_POSES) -> np.ndarray:
    """Indices of `count` samples with a joint solution, spread evenly over them."""
    good = np.flatnonzero(np.all(np.isfinite(np.asarray(trajectory.q)), axis=1))
    if len(good) <= count:
        return good
    return good[np.round(np.linspace(0, len(good) - 1, count)).astype(int)]


def robot_segments(cell: Cell, q: np.ndarray, track: np.ndarray | None = None
                   ) -> list[np.ndarray]:
    """q : (m, 6) joint angles, rad -> per pose (2 * joints, 3) m, base frame: each URDF joint
    as a segment from its parent's link frame to its child's (the last ends at the laser
    frame). track : (m,) a track's positions, m (the base frame is then the base's at 0)."""
    from ..robot.links import link_poses, load_chain

    chain = load_chain(str(cell.robot.urdf_path))
    poses = link_poses(chain, q)
    if track is not None:
        shift = cell.track.shift(track)
        poses = {name: shift @ T for name, T in poses.items()}
    return [np.stack([poses[end][m, :3, 3] for j in chain.joints for end in (j.parent, j.child)])
            for m in range(len(q))]


def robot_trace(trajectory: Trajectory, cell: Cell) -> dict[str, Any]:
    idx = robot_pose_samples(trajectory)
    rows: list[list[float] | None] = []
    text: list[str | None] = []
    track = None if trajectory.track is None else np.asarray(trajectory.track)[idx]
    for k, segments in zip(idx, robot_segments(cell, np.asarray(trajectory.q)[idx], track),
                           strict=True):
        for a, b in segments.reshape(-1, 2, 3):
            rows += [*_mm(np.stack([a, b])), None]
            text += [f"t {trajectory.t[k]:.2f} s"] * 2 + [None]
    return {"type": "scatter3d", "mode": "lines+markers",
            "name": f"robot at {len(idx)} poses (link frames)", **_columns(rows),
            "text": text, "hoverinfo": "text", "line": {"color": ROBOT, "width": 7},
            "marker": {"size": 3, "color": ROBOT}}


def problem_traces(report: dict[str, Any], trajectory: Trajectory,
                   cell: Cell) -> list[dict[str, Any]]:
    """Unreachable poses and runs, collisions and uncovered regions, where report.json has
    any (positions in the part frame, collisions' `where_mm` in the base frame)."""
    traces = []
    tcp = _moved(cell.base_T_part, np.asarray(trajectory.tcp)[:, :3])
    points, text = [], []
    for item in report.get("unreachable", []):
        if "samples" in item:
            a, b = item["samples"]
            run = np.arange(a, b + 1)[::max(1, (b - a) // 20)]
            points += list(tcp[run])
            text += [f"{item['reason']} (samples {a}..{b}, {item['kind']})"] * len(run)
        else:
            points.append(_moved(cell.base_T_part, np.array(item["position_mm"]) * 1e-3)[0])
            text.append(f"{item['reason']} (viewpoint {item['viewpoint']})")
    if points:
        traces.append({"type": "scatter3d", "mode": "markers",
                       "name": f"unreachable ({len(report['unreachable'])})",
                       **_columns(_mm(np.array(points))), "text": text, "hoverinfo": "text",
                       "marker": {"size": 4, "color": UNREACHABLE, "symbol": "x"}})
    hits = report.get("collisions", [])
    if hits:
        traces.append({"type": "scatter3d", "mode": "markers", "name": f"collisions ({len(hits)})",
                       **_columns([h["where_mm"] for h in hits]),
                       "text": [f"{' / '.join(h['bodies'])}: clearance "
                                f"{h['min_clearance_mm']} mm" for h in hits],
                       "hoverinfo": "text",
                       "marker": {"size": 6, "color": COLLISION, "symbol": "diamond"}})
    regions = report.get("uncovered_regions", [])
    if regions:
        traces += _region_traces(regions, cell)
    return traces


def _region_traces(regions: list[dict[str, Any]], cell: Cell) -> list[dict[str, Any]]:
    centres = _moved(cell.base_T_part, np.array([r["centroid_mm"] for r in regions]) * 1e-3)
    boxes = []
    # The box's edges as one closed loop over the bottom, then the top, then the risers.
    loop = [(0, 0), (1, 0), (1, 1), (0, 1), (0, 0)]
    for r in regions:
        lo, hi = (np.array(c) * 1e-3 for c in r["bbox_mm"])

        def corner(ix: int, iy: int, iz: int, lo=lo, hi=hi) -> np.ndarray:
            return np.array([(lo, hi)[ix][0], (lo, hi)[iy][1], (lo, hi)[iz][2]])

        edges = [[corner(x, y, z) for x, y in loop] for z in (0, 1)]
        edges += [[corner(x, y, 0), corner(x, y, 1)] for x, y in loop[:4]]
        boxes += [_moved(cell.base_T_part, np.array(e)) for e in edges]
    label = f"uncovered regions ({len(regions)})"
    return [{"type": "scatter3d", "mode": "markers", "name": label, "legendgroup": "uncovered",
             **_columns(_mm(centres)),
             "text": [f"{r['area_mm2']} mm², cause: {r.get('cause', 'unknown')}"
                      for r in regions], "hoverinfo": "text",
             "marker": {"size": [float(np.clip(math.sqrt(r["area_mm2"]) / 4, 4, 16))
                                 for r in regions], "color": UNCOVERED, "symbol": "circle"}},
            {"type": "scatter3d", "mode": "lines", "name": label, "legendgroup": "uncovered",
             "showlegend": False, **_columns(_broken(boxes)), "hoverinfo": "skip",
             "line": {"color": UNCOVERED, "width": 3}}]


def axes_trace(T: np.ndarray, name: str) -> dict[str, Any]:
    """The frame T's x, y and z axes, AXIS_MM long, coloured x red, y green, z blue."""
    origin = T[:3, 3]
    rows: list[list[float] | None] = []
    colours: list[str] = []
    for k in range(3):
        rows += [*_mm(np.stack([origin, origin + T[:3, k] * AXIS_MM * 1e-3])), None]
        colours += [AXIS_COLOURS[k]] * 3
    return {"type": "scatter3d", "mode": "lines", "name": f"{name} (x red, y green, z blue)",
            **_columns(rows), "hoverinfo": "name", "line": {"color": colours, "width": 6}}


def scale_trace(cell: Cell) -> dict[str, Any]:
    """A SCALE_MM bar along the base frame's x at the table's corner nearest the robot."""
    corners = np.array([[x, y, 0.5] for x in (-0.5, 0.5) for y in (-0.5, 0.5)])
    top = _moved(cell.base_T_table, corners * cell.table_size)
    start = top[np.argmin(np.linalg.norm(top[:, :2], axis=1))]
    bar = np.stack([start, start + np.array([SCALE_MM * 1e-3, 0.0, 0.0])])
    return {"type": "scatter3d", "mode": "lines+markers+text",
            "name": f"scale: {SCALE_MM:g} mm", **_columns(_mm(bar)),
            "text": ["", f"{SCALE_MM:g} mm"], "textposition": "top center", "hoverinfo": "name",
            "line": {"color": "#000000", "width": 8},
            "marker": {"size": 3, "color": "#000000", "symbol": "square"}}


def figure(plan: Plan, surface: Surface, cell: Cell, trajectory: Trajectory,
           report: dict[str, Any]) -> dict[str, Any]:
    """The view's plotly figure: {"data": traces, "layout": ...}, robot base frame, mm."""
    data = [part_trace(surface, cell), table_trace(cell), *obstacle_traces(cell),
            *path_traces(trajectory, cell),
            robot_trace(trajectory, cell), *problem_traces(report, trajectory, cell),
            axes_trace(np.eye(4), "robot base frame"), axes_trace(cell.base_T_part, "part frame"),
            scale_trace(cell)]
    scene = {"aspectmode": "data",
             **{f"{a}axis": {"title": {"text": f"{a} (mm, robot base frame)"}} for a in "xyz"}}
    return {"data": data,
            "layout": {"height": 760, "margin": {"l": 0, "r": 0, "t": 0, "b": 0},
                       "scene": scene, "legend": {"x": 0, "y": 1}}}


def caption(plan: Plan, report: dict[str, Any]) -> str:
    """One line: what was flown, and how it went."""
    words = [f"{report['robot']}, part {plan.part.name} at --part-pose={report['part_pose']}",
             f"{report['reachable_fraction']:.1%} of {report['n_viewpoints']} viewpoints "
             "reachable and clear", f"cycle {report['cycle_time_s']:.2f} s"]
    if "coverage_fraction" in report:
        words.append(f"coverage {100 * report['coverage_fraction']:.2f} %")
    return "; ".join(words)


def render(plan: Plan, surface: Surface, cell: Cell, trajectory: Trajectory,
           report: dict[str, Any]) -> str:
    import html

    from plotly.offline import get_plotlyjs

    data = json.dumps(figure(plan, surface, cell, trajectory, report), separators=(",", ":"),
                      allow_nan=False)
    # Replaced last: nothing in the library's own text is taken for a placeholder.
    return (TEMPLATE.replace("@CAPTION@", html.escape(caption(plan, report)))
            .replace("@TITLE@", html.escape(f"twin simulate: {plan.part.name}"))
            .replace("@DATA@", data.replace("</", "<\\/"))
            .replace("@PLOTLY@", get_plotlyjs()))


def write_view(out: Path, plan: Plan, surface: Surface, cell: Cell, trajectory: Trajectory,
               report: dict[str, Any]) -> Path:
    """out/view.html."""
    return atomic_write_text(Path(out) / VIEW, render(plan, surface, cell, trajectory, report))


TEMPLATE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>@TITLE@</title>
<style>
body{font:14px system-ui,sans-serif;margin:1em;color:#222}
h1{font-size:1.3em;margin:.2em 0}.note{color:#666}
#view3d{width:100%;border:1px solid #ccc}
</style>
<script>@PLOTLY@</script>
</head>
<body>
<h1>@TITLE@</h1>
<p>@CAPTION@</p>
<p class="note">Robot base frame, mm. Drag: rotate, wheel: zoom, click a legend entry to hide
it. Scan strokes solid, transits dashed, cones point the way the laser frame travels; the
robot is drawn as segments between its link frames at a few poses of the cycle.</p>
<div id="view3d"></div>
<p id="js-status" class="note">(the 3D view needs JavaScript)</p>
<script type="application/json" id="twin-data">@DATA@</script>
<script>
window.addEventListener('error', function (e) {
  document.body.setAttribute('data-js-error', String(e.message));
});
(function () {
'use strict';
var fig = JSON.parse(document.getElementById('twin-data').textContent);
var div = document.getElementById('view3d');
Plotly.newPlot(div, fig.data, fig.layout, {displaylogo: false, responsive: true}).then(function () {
  var names = div.data.map(function (t) { return t.name; });
  document.getElementById('js-status').textContent = 'view ready: ' + names.length + ' traces';
  document.body.setAttribute('data-traces', names.join('|'));
  document.body.setAttribute('data-viewer', 'ready');
});
})();
</script>
</body></html>
"""
