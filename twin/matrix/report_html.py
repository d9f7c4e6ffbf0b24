"""DIR/report.html: one self-contained page that works offline.

Everything is inline: the CSS, plotly.js (the charts and the 3D view; embedded once, ~4.8 MB,
so the page needs no network), a small script of our own (the sortable table, the full-width
view of a map on click, the traces of the chosen combination), the data as JSON and the
pictures as base64 PNG data URIs. On top, the paper's Table 1 per part and the scan time
against accuracy chart (twin.matrix.decide), then every row and each column's definition.
The viewer shows the part (its mesh reduced to at most MAX_FACES triangles), the scan path of
the chosen combination and its captured cloud (reduced to a point budget shared by the
combinations).

When the script has run it sets `data-viewer="ready"` on <body>; an uncaught error sets
`data-js-error`. The browser test reads both from the rendered DOM."""

from __future__ import annotations

import base64
import html
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write_bytes, atomic_write_json, atomic_write_text
from ..pipeline.defaults import DEFAULT_METHODS
from .combos import Combo, safe_name
from .decide import charts, definitions_html, table1_html
from .table import COLUMNS, text_rows

MAX_FACES = 10_000
CLOUD_BUDGET = 60_000
CLOUD_MIN, CLOUD_MAX = 2_000, 20_000
# Pictures the later stages leave in a combination's folder, shown under the viewer.
PICTURES = ("deviation.png", "coverage.png")
SAMPLING_PICTURE = "sampling.png"
PREVIEW = "preview.json"
# The pictures as the page embeds them, made by the row (write_pictures).
PICTURE_URIS = "pictures.json"
SAMPLING_BUDGET = (11, 41)  # planes, points: `twin plot-sampling`'s defaults
# The maps as drawn (990 px wide): a click shows them at full width, where a smaller copy would
# blur. A deviation map is ~220 kB of base64 at this size, twice its 560 px copy's.
PICTURE_SIDE, PICTURE_COLOURS = 1000, 128


def decimate_mesh(vertices: np.ndarray, faces: np.ndarray,
                  max_faces: int = MAX_FACES) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering on a grid, coarsened until at most `max_faces` triangles remain.

    vertices : (n, 3) float; faces : (m, 3) int. Returns (n', 3) float cluster means and
    (m', 3) int faces without degenerate or repeated triangles.
    """
    vertices, faces = np.asarray(vertices, float), np.asarray(faces, np.int64)
    if len(faces) <= max_faces:
        return vertices, faces
    lo = vertices.min(axis=0)
    extent = np.ptp(vertices, axis=0)
    area = float(np.prod(np.sort(extent)[1:])) or 1.0  # the two largest extents
    size = np.sqrt(area / max_faces)
    while True:
        cells = np.floor((vertices - lo) / size).astype(np.int64)
        _, inverse = np.unique(_row_keys(cells), return_inverse=True)
        inverse = inverse.reshape(-1)
        f = inverse[faces]
        keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
        f = f[keep]
        _, first = np.unique(_row_keys(np.sort(f, axis=1)), return_index=True)
        f = f[np.sort(first)]
        if len(f) <= max_faces:
            break
        size *= 1.25
    counts = np.bincount(inverse)
    means = np.stack([np.bincount(inverse, weights=vertices[:, k]) for k in range(3)], 1)
    used, f = np.unique(f, return_inverse=True)
    return (means / counts[:, None])[used], f.reshape(-1, 3)


def _row_keys(rows: np.ndarray) -> np.ndarray:
    """(n, 3) non-negative int rows -> (n,) keys in the rows' lexicographic order, so that a
    1-D np.unique replaces unique(axis=0) (ten times slower on a million rows); the rows
    themselves where the keys would not fit in int64."""
    radix = rows.max(axis=0) + 1
    if float(np.prod(radix.astype(float))) >= 2.0 ** 63:
        return np.ascontiguousarray(rows).view([("", rows.dtype)] * 3).ravel()
    return (rows[:, 0] * radix[1] + rows[:, 1]) * radix[2] + rows[:, 2]


def subsample(n: int, budget: int, seed: int = 0) -> np.ndarray:
    """(k,) int sorted indices of at most `budget` of n items, the same for the same inputs."""
    if n <= budget:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, budget, replace=False))


def _mm(a: np.ndarray, decimals: int = 1) -> list[float]:
    return np.round(np.asarray(a, float) * 1e3, decimals).ravel().tolist()


def png_uri(path: Path, max_side: int = PICTURE_SIDE, colours: int = PICTURE_COLOURS) -> str:
    """A PNG as a data URI, shrunk to `max_side` pixels and a palette of `colours`: a speckled
    deviation map is ~0.7 MB at full size, a few hundred kB of base64 per combination."""
    from PIL import Image  # matplotlib's own dependency

    with Image.open(path) as im:
        im = im.convert("RGB")
        im.thumbnail((max_side, max_side), Image.Resampling.LANCZOS)
        buf = io.BytesIO()
        im.quantize(colours).save(buf, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def write_pictures(folder: Path) -> Path | None:
    """folder/pictures.json: the row's maps as the page embeds them (png_uri), made where the row
    runs, beside the others, not by the page's writer one after another once every row is
    done (~0.1 CPU s a map)."""
    uris = {name: png_uri(folder / name) for name in PICTURES if (folder / name).is_file()}
    return atomic_write_json(folder / PICTURE_URIS, uris) if uris else None


def _pictures(folder: Path) -> dict[str, str]:
    """The maps of a row's folder as data URIs: those its pictures.json holds, the others (a
    folder from before it, or a file it lacks) made now."""
    try:
        made = json.loads((folder / PICTURE_URIS).read_text("utf-8"))
    except (OSError, ValueError):
        made = {}
    made = made if isinstance(made, dict) else {}
    return {name: made[name] if isinstance(made.get(name), str) else png_uri(folder / name)
            for name in PICTURES if (folder / name).is_file()}


def _path_strokes(plan: dict[str, Any]) -> list[dict[str, Any]]:
    pos = [v["position"] for v in plan.get("viewpoints", [])]
    return [{"kind": seg["kind"], "p": _mm(np.array([pos[i] for i in seg["viewpoints"]]))}
            for seg in plan.get("path", [])]


def write_preview(folder: Path, cloud: Any = None) -> Path | None:
    """folder/preview.json: at most CLOUD_MAX points of folder/cloud.ply (mm) with a 0..1
    colour key (capture order), so the page never rereads a cloud of millions of points.
    cloud : that file's cloud when it is read already (twin.laser.cloud.Cloud)."""
    path = folder / "cloud.ply"
    if cloud is None:
        if not path.is_file():
            return None
        from ..laser.cloud import read_ply

        cloud = read_ply(path)[0]  # metres, whatever unit the file is in
    keep = subsample(len(cloud.points), CLOUD_MAX)
    frame = np.asarray(cloud.frame, float)[keep]
    span = float(np.ptp(frame)) if len(frame) else 0.0
    colour = (frame - frame.min()) / span if span > 0 else np.zeros_like(frame)
    return atomic_write_json(folder / PREVIEW, {"n": len(cloud.points),
                                                "p": _mm(cloud.points[keep]),
                                                "c": np.round(colour, 3).tolist()})


def _cloud(folder: Path, budget: int) -> dict[str, Any] | None:
    """The preview's points reduced to `budget`."""
    path = folder / PREVIEW
    if not path.is_file():
        return None
    data = json.loads(path.read_text("utf-8"))
    keep = subsample(len(data["c"]), budget)
    p = np.asarray(data["p"]).reshape(-1, 3)[keep]
    return {"n": data["n"], "p": p.ravel().tolist(), "c": np.asarray(data["c"])[keep].tolist()}


def _part_mesh(combo: Combo) -> dict[str, Any]:
    from ..parts.load import load_part

    s = combo.settings
    mesh = load_part(combo.part, unit=s.unit, faces=s.faces).to_mesh()
    v, f = decimate_mesh(mesh.vertices, mesh.faces)
    return {"v": _mm(v), "f": f.ravel().tolist()}


def sampling_picture(out: Path, combos: Sequence[Combo]) -> dict[str, str]:
    """Per part, DIR/<part>/sampling.png (every chosen sampler on the middle section at the
    matrix's budget, `twin plot-sampling`'s picture) as a data URI; {} without that command.

    Each sampler runs in a child of its own (`isolated`): one that crashes in native code is
    a "failed" line of the picture, not the end of the matrix."""
    try:
        from ..cli.plot_sampling import PAPER_ORDER, draw, sampled
    except ImportError:
        return {}
    from ..parts.load import load_part
    from ..registry import default_host
    from .isolate import ChildDied, isolated

    host = default_host()
    rank = {name: i for i, name in enumerate(PAPER_ORDER)}

    def one(name: str, surface, k: int, m: int, n: int) -> dict[str, Any]:
        try:
            return isolated(lambda: sampled(host, name, surface, k, m, n))
        except ChildDied as exc:
            return {"points": np.empty((0, 3)), "s": None, "note": f"failed: {exc}"}

    pictures = {}
    for label in dict.fromkeys(c.part_label for c in combos):
        mine = [c for c in combos if c.part_label == label]
        names = sorted({c.sampler for c in mine}, key=lambda n: (rank.get(n, len(rank)), n))
        m, n = mine[0].budget or SAMPLING_BUDGET
        s = mine[0].settings
        surface = load_part(mine[0].part, unit=s.unit, faces=s.faces)
        rows = [(name, one(name, surface, m // 2, m, n)) for name in names]
        path = out / safe_name(label) / SAMPLING_PICTURE
        atomic_write_bytes(path, draw(surface, m // 2, m, n, rows, "png"))
        pictures[label] = png_uri(path, max_side=2 * PICTURE_SIDE)  # never enlarged
    return pictures


def gather(out: Path, combos: Sequence[Combo], rows: Sequence[dict[str, Any]],
           sampling: bool = True) -> dict[str, Any]:
    """The page's data: parts' meshes, and per combination its path, cloud and pictures;
    `sampling`: with the sampling pictures."""
    budget = int(np.clip(CLOUD_BUDGET // max(len(combos), 1), CLOUD_MIN, CLOUD_MAX))
    parts: dict[str, Any] = {}
    items = []
    for combo, row in zip(combos, rows, strict=True):
        if combo.part_label not in parts:
            parts[combo.part_label] = _part_mesh(combo)
        folder = out / combo.folder
        plan_file = folder / "plan.json"
        plan = json.loads(plan_file.read_text("utf-8")) if plan_file.is_file() else {}
        items.append({"id": str(combo.folder), "part": combo.part_label,
                      "label": " / ".join(combo.names), "status": row.get("status"),
                      "default": dict(combo.methods) == DEFAULT_METHODS,
                      "path": _path_strokes(plan), "cloud": _cloud(folder, budget),
                      "pictures": _pictures(folder)})
    return {"parts": parts, "combos": items,
            "sampling": sampling_picture(out, combos) if sampling else {}}


def table_html(rows: Sequence[dict[str, Any]], combos: Sequence[Combo]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h, _ in COLUMNS)
    body = []
    for combo, row, cells in zip(combos, rows, text_rows(rows), strict=True):
        ok = "ok" if str(row.get("status", "")).startswith("ok") else "bad"
        tds = "".join(f"<td>{html.escape(c)}</td>" for c in cells)
        body.append(f'<tr class="{ok}" data-combo="{html.escape(str(combo.folder))}">{tds}</tr>')
    return (f'<div class="scroll"><table id="matrix"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table></div>')


def render(out: Path, combos: Sequence[Combo], rows: Sequence[dict[str, Any]],
           sampling: bool = True) -> str:
    from plotly.offline import get_plotlyjs

    data = json.dumps({**gather(out, combos, rows, sampling), "charts": charts(combos, rows)},
                      separators=(",", ":"), allow_nan=False)
    # Replaced last: nothing in the library's own text is taken for a placeholder.
    return (TEMPLATE.replace("@TABLE@", table_html(rows, combos))
            .replace("@TABLE1@", table1_html(combos, rows))
            .replace("@DEFINITIONS@", definitions_html())
            .replace("@DATA@", data.replace("</", "<\\/"))
            .replace("@N@", str(len(combos)))
            .replace("@PLOTLY@", get_plotlyjs()))


def write_report(out: str | Path, combos: Sequence[Combo],
                 rows: Sequence[dict[str, Any]], sampling: bool = True) -> Path:
    out = Path(out)
    return atomic_write_text(out / "report.html", render(out, combos, rows, sampling))


TEMPLATE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>twin matrix: @N@ combinations</title>
<style>
body{font:14px system-ui,sans-serif;margin:1.5em;color:#222}
h1{font-size:1.4em}h2{font-size:1.15em;margin-top:1.6em}
table{border-collapse:collapse;font-size:12px}
.scroll{overflow-x:auto;max-width:100%}
th,td{border:1px solid #ccc;padding:3px 6px;text-align:right;white-space:nowrap}
th{white-space:normal;max-width:7em;vertical-align:bottom}
td:nth-child(-n+4),td:nth-last-child(-n+2){text-align:left}
th{background:#eef;cursor:pointer;user-select:none;position:sticky;top:0}
th[aria-sort=ascending]::after{content:" \\25b2"}th[aria-sort=descending]::after{content:" \\25bc"}
tr.bad td{background:#fee}tr.sel td{background:#dde8ff}tbody tr{cursor:pointer}
#view{display:flex;gap:1em;flex-wrap:wrap;align-items:flex-start}
#view3d{flex:1 1 640px;min-width:480px;border:1px solid #ccc}
.pics img{max-width:440px;display:block;margin-bottom:.5em}.note{color:#666}
.pics img,#sampling img{cursor:zoom-in}
#zoom{position:fixed;inset:0;background:rgba(0,0,0,.88);overflow:auto;z-index:10;cursor:zoom-out}
#zoom img{width:100%;height:auto;display:block;background:#fff}
table.table1 td{min-width:6em}table.table1 tbody th{text-align:left;cursor:help;background:#f4f4fa}
td.best{background:#cfeccf;font-weight:bold}td.best::after{content:" \\2605"}
td.tie{background:#eef6e6}dt{font-weight:bold;margin-top:.4em}dd{margin-left:1.5em}
.chart{width:100%;max-width:1100px}
</style>
<script>@PLOTLY@</script>
</head>
<body>
<h1>Scan-path matrix: @N@ combinations</h1>
<h2>Table 1: the methods side by side</h2>
<p class="note">As the paper's Table 1, a column per combination (the tool's defaults, the
paper's method, first). &#9733; marks the best value of a figure among the ok rows; a figure
measured over several noise seeds is marked best only where its 95 % interval separates from
every other's, and the ones it cannot be told from are shaded (tie). Hover a figure's name for
its definition.</p>
@TABLE1@
<h2>Scan time against accuracy</h2>
<p class="note">Each point a combination; the dotted line joins the ok rows that no other ok
row beats in both (the Pareto front). The menu chooses the accuracy figure; deviation figures
carry their 95 % intervals when flown with several seeds.</p>
<div id="charts"></div>
<h2>Every row</h2>
<p class="note">Click a column header to sort, a row to show that combination below.
Empty cells: the stage that makes the figure did not run.</p>
@TABLE@
<h2>Columns</h2>
@DEFINITIONS@
<h2>Sampling</h2><div id="sampling"></div>
<h2>3D view</h2>
<p><label>combination <select id="pick"></select></label>
<label><input type="checkbox" id="show-mesh" checked> part</label>
<label><input type="checkbox" id="show-path" checked> scan path</label>
<label><input type="checkbox" id="show-cloud" checked> cloud</label>
<span class="note">drag: rotate, wheel: zoom</span></p>
<div id="view"><div id="view3d"></div>
<div><p id="info" class="note"></p><div class="pics" id="pics"></div></div></div>
<p id="js-status" class="note">(the 3D view needs JavaScript)</p>
<div id="zoom" hidden><img alt="map at full width"></div>
<script type="application/json" id="twin-data">@DATA@</script>
<script>
window.addEventListener('error', function (e) {
  document.body.setAttribute('data-js-error', String(e.message));
});
(function () {
'use strict';
var data = JSON.parse(document.getElementById('twin-data').textContent);
var byId = {};
data.combos.forEach(function (c) { byId[c.id] = c; });

// --- the sortable table: numbers numerically, text alphabetically, empty cells last ---
var table = document.getElementById('matrix');
var heads = table.tHead.rows[0].cells, sortCol = -1, ascending = true;
function sortKey(td) {
  var t = td.textContent.trim();
  return /^-?\\d+(\\.\\d+)?$/.test(t) ? parseFloat(t) : t.toLowerCase();
}
function sortBy(col) {
  ascending = sortCol === col ? !ascending : true; sortCol = col;
  var body = table.tBodies[0], rows = Array.prototype.slice.call(body.rows);
  rows.sort(function (a, b) {
    var x = sortKey(a.cells[col]), y = sortKey(b.cells[col]);
    if (x === '' || y === '') { return (x === '') - (y === ''); }
    var c = typeof x === typeof y ? (x < y ? -1 : x > y ? 1 : 0) : (typeof x === 'number' ? -1 : 1);
    return ascending ? c : -c;
  });
  rows.forEach(function (r) { body.appendChild(r); });
  for (var i = 0; i < heads.length; i++) { heads[i].removeAttribute('aria-sort'); }
  heads[col].setAttribute('aria-sort', ascending ? 'ascending' : 'descending');
}
Array.prototype.forEach.call(heads, function (th, i) {
  th.addEventListener('click', function () { sortBy(i); });
});

// --- the charts (plotly, embedded above) ---
var chartsDiv = document.getElementById('charts');
Object.keys(data.charts).forEach(function (part) {
  var div = document.createElement('div'); div.className = 'chart';
  div.setAttribute('data-part', part); chartsDiv.appendChild(div);
  var fig = data.charts[part];
  fig.layout.title = {text: part, x: 0.5};
  Plotly.newPlot(div, fig.data, fig.layout, {responsive: true, displaylogo: false});
});
if (!Object.keys(data.charts).length) {
  chartsDiv.innerHTML = '<p class="note">No row has both a measuring time and an accuracy ' +
    'figure.</p>';
}

// --- a map or picture at full width on click, closed by another ---
var zoom = document.getElementById('zoom'), zoomImg = zoom.querySelector('img');
document.addEventListener('click', function (e) {
  var t = e.target;
  if (t.tagName === 'IMG' && t.closest('.pics, #sampling')) {
    zoomImg.src = t.src; zoom.hidden = false;
  } else if (t.closest('#zoom')) {
    zoom.hidden = true;
  }
});

// --- pictures ---
var sampling = document.getElementById('sampling');
Object.keys(data.sampling).forEach(function (part) {
  var img = document.createElement('img'); img.src = data.sampling[part]; img.alt = part;
  img.style.maxWidth = '100%'; sampling.appendChild(img);
});
if (!Object.keys(data.sampling).length) {
  sampling.innerHTML = '<p class="note">No sampling picture: twin plot-sampling is not ' +
    'installed.</p>';
}

// --- the 3D view: plotly's (WebGL), the camera kept from one combination to the next ---
var view3d = document.getElementById('view3d');
var pick = document.getElementById('pick'), info = document.getElementById('info');
var pics = document.getElementById('pics');
var current = null;
data.combos.forEach(function (c) {
  var o = document.createElement('option'); o.value = c.id;
  o.textContent = c.part + ': ' + c.label + ' (' + c.status + ')'; pick.appendChild(o);
});
function columns(flat) {  // [x0, y0, z0, x1, ...] -> {x: [...], y: [...], z: [...]}
  var out = {x: [], y: [], z: []};
  for (var i = 0; i < flat.length; i += 3) {
    out.x.push(flat[i]); out.y.push(flat[i + 1]); out.z.push(flat[i + 2]);
  }
  return out;
}
function strokes(kind) {  // every segment of a kind as one line, broken between segments
  var out = {x: [], y: [], z: []};
  current.path.filter(function (s) { return s.kind === kind; }).forEach(function (s) {
    var c = columns(s.p);
    ['x', 'y', 'z'].forEach(function (k) { out[k] = out[k].concat(c[k], [null]); });
  });
  return out;
}
function select(id) {
  current = byId[id]; if (!current) { return; }
  pick.value = id;
  Array.prototype.forEach.call(table.tBodies[0].rows, function (r) {
    r.classList.toggle('sel', r.getAttribute('data-combo') === id);
  });
  var scans = current.path.filter(function (s) { return s.kind === 'scan'; }).length;
  info.textContent = current.part + ': ' + current.label + ', status ' + current.status + '; ' +
    scans + ' scan strokes; ' + (current.cloud ? current.cloud.n + ' cloud points (' +
    current.cloud.p.length / 3 + ' shown)' : 'no cloud (laser stage not run)') + '.';
  pics.innerHTML = '';
  var names = Object.keys(current.pictures);
  names.forEach(function (name) {
    var im = document.createElement('img'); im.src = current.pictures[name]; im.alt = name;
    im.title = name; pics.appendChild(im);
  });
  if (!names.length) {
    pics.innerHTML = '<p class="note">No deviation or coverage maps for this combination.</p>';
  }
  draw();
}
function draw() {
  if (!current) { return; }
  var traces = [];
  if (document.getElementById('show-mesh').checked) {
    var m = data.parts[current.part], v = columns(m.v), f = columns(m.f);
    traces.push({type: 'mesh3d', name: 'part', x: v.x, y: v.y, z: v.z, i: f.x, j: f.y, k: f.z,
                 color: '#c8c8d4', flatshading: true, hoverinfo: 'skip', showlegend: true});
  }
  if (current.cloud && document.getElementById('show-cloud').checked) {
    var p = columns(current.cloud.p);
    traces.push({type: 'scatter3d', mode: 'markers', name: 'cloud (capture order)',
                 x: p.x, y: p.y, z: p.z, hoverinfo: 'skip',
                 marker: {size: 1.5, color: current.cloud.c, colorscale: 'Jet'}});
  }
  if (document.getElementById('show-path').checked) {
    [['scan', '#d62', 'solid', 'scan strokes'], ['transit', '#36c', 'dash', 'transits']]
      .forEach(function (k) {
        var line = strokes(k[0]);
        traces.push({type: 'scatter3d', mode: 'lines', name: k[3], x: line.x, y: line.y,
                     z: line.z, line: {color: k[1], width: 4, dash: k[2]}});
      });
  }
  Plotly.react(view3d, traces, {
    height: 560, margin: {l: 0, r: 0, t: 0, b: 0}, uirevision: 'keep',
    scene: {aspectmode: 'data', xaxis: {title: {text: 'x (mm)'}},
            yaxis: {title: {text: 'y (mm)'}}, zaxis: {title: {text: 'z (mm)'}}},
    legend: {x: 0, y: 1}}, {displaylogo: false, responsive: true});
}
pick.addEventListener('change', function () { select(pick.value); });
['show-mesh', 'show-path', 'show-cloud'].forEach(function (id) {
  document.getElementById(id).addEventListener('change', draw);
});
Array.prototype.forEach.call(table.tBodies[0].rows, function (r) {
  r.addEventListener('click', function () { select(r.getAttribute('data-combo')); });
});
// The paper's method opens the view (the tool's defaults), else the first with a cloud.
var withCloud = data.combos.filter(function (c) { return c.cloud; });
var first = withCloud.filter(function (c) { return c.default; })[0] || withCloud[0] ||
  data.combos[0];
if (first) { select(first.id); }
document.getElementById('js-status').textContent = 'viewer ready: ' + data.combos.length +
  ' combinations';
document.body.setAttribute('data-viewer', 'ready');
})();
</script>
</body></html>
"""
