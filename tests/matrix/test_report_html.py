"""report.html: self-contained, and its script runs without errors in headless Chromium."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
import trimesh
from matrix.matrix_cases import SAMPLERS

from twin.matrix.report_html import decimate_mesh, subsample
from twin.matrix.table import COLUMNS

CHROMIUM = "/usr/bin/chromium"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")


def dump_dom(page, profile) -> str:
    if not shutil.which(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is missing (not installed): run scripts/ensure-chromium")
    result = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}",
                             "--virtual-time-budget=5000", "--dump-dom", page.as_uri()],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout


PLOTLY_BANNER = "* plotly.js v"


def test_report_renders_in_headless_chromium(local_run, tmp_path):
    out, _ = local_run
    page = out / "report.html"
    text = page.read_text()
    assert text.count(PLOTLY_BANNER) == 1  # the charting library embedded once
    # Offline: nothing fetched from anywhere, every picture inline. The library's own text
    # holds link strings for features the page does not use (map tiles, its logo).
    ours = re.sub(r"<script>/\*\*\s*\* plotly\.js.*?</script>", "", text, flags=re.S)
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", ours)
    assert "@DATA@" not in ours and "@TABLE@" not in ours and "@PLOTLY@" not in ours
    dom = dump_dom(page, tmp_path / "profile")
    body = re.search(r"<body[^>]*>", dom).group(0)
    assert 'data-viewer="ready"' in body, body
    assert "data-js-error" not in body, body
    assert f"viewer ready: {len(SAMPLERS)} combinations" in dom
    assert dom.count("<tr class=") == len(SAMPLERS)
    assert 'class="ok sel"' in dom or 'class="bad sel"' in dom  # a combination is shown
    # Table 1: a column per combination, the best of a figure marked among the ok rows
    table1 = re.search(r'<table class="table1".*?</table>', dom, flags=re.S).group(0)
    assert table1.count("<th data-combo=") == len(SAMPLERS)
    assert 'class="best"' in table1
    # the chart was drawn by plotly: its SVG is in the page, a trace per sampler and the front
    chart = re.search(r'<div class="chart[^"]*" data-part="freeform-500x250".*', dom,
                      flags=re.S).group(0)
    assert "main-svg" in chart and "Pareto front" in chart
    assert dom.count("<dt>") == len(COLUMNS)  # every column defined
    # the 3D view drawn by plotly (WebGL): part, cloud and path of the chosen combination
    view = re.search(r'<div id="view3d".*?<div><p id="info"', dom, flags=re.S).group(0)
    assert "js-plotly-plot" in view and "gl-container" in view
    assert "scan strokes" in view and "cloud (capture order)" in view


def test_decimated_mesh_stays_on_the_part_and_within_budget():
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=0.1)  # 20480 faces
    v, f = decimate_mesh(mesh.vertices, mesh.faces, max_faces=2000)
    assert 500 < len(f) <= 2000
    assert f.min() >= 0 and f.max() < len(v)
    assert np.all(f[:, 0] != f[:, 1]) and np.all(f[:, 1] != f[:, 2])
    radius = np.linalg.norm(v, axis=1)
    assert np.all(radius <= 0.1 + 1e-12) and np.all(radius > 0.09)  # cluster means: near it
    same_v, same_f = decimate_mesh(mesh.vertices, mesh.faces, max_faces=len(mesh.faces))
    assert np.array_equal(same_f, mesh.faces) and np.array_equal(same_v, mesh.vertices)


def test_subsample_is_sorted_unique_and_repeatable():
    idx = subsample(1000, 100)
    assert len(idx) == 100 and np.all(np.diff(idx) > 0) and idx.max() < 1000
    assert np.array_equal(idx, subsample(1000, 100))
    assert np.array_equal(subsample(50, 100), np.arange(50))


def test_a_rows_pictures_are_embedded_as_the_row_made_them(tmp_path):
    """report.html takes a row's maps from its pictures.json (made in the row's worker), and
    makes those it lacks."""
    from PIL import Image

    from twin.matrix.report_html import PICTURE_URIS, _pictures, png_uri, write_pictures

    for name, colour in (("deviation.png", (200, 30, 30)), ("coverage.png", (30, 200, 30))):
        Image.new("RGB", (40, 30), colour).save(tmp_path / name)
    write_pictures(tmp_path)
    assert _pictures(tmp_path) == {name: png_uri(tmp_path / name)
                                   for name in ("deviation.png", "coverage.png")}
    (tmp_path / PICTURE_URIS).write_text('{"deviation.png": "data:kept"}')
    assert _pictures(tmp_path) == {"deviation.png": "data:kept",
                                   "coverage.png": png_uri(tmp_path / "coverage.png")}
