from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("OCP", reason="STEP/IGES tests need the cad extra (pip install .[cad])")


@pytest.fixture(scope="session")
def cad_files(tmp_path_factory) -> dict[str, Path]:
    """The built-in parts written by parts/export_step.py, once per session (OCP is slow)."""
    from twin_parts.export_step import export

    out = tmp_path_factory.mktemp("cad")
    return {
        "step-mm": export("freeform-500x250", out / "mm", unit="mm"),
        "step-m": export("freeform-500x250", out / "m", unit="m"),
        "iges": export("freeform-500x250", out / "iges", fmt="iges"),
        "door-split": export("door-panel", out / "split", split_v=[0.5]),
        "door-sheet": export("door-panel", out / "sheet", solid=False, split_v=[0.3, 0.6]),
    }


@pytest.fixture(scope="session")
def general_files(tmp_path_factory) -> dict[str, Path]:
    """Faces whose planes x = const are not iso-lines, made with OpenCascade at test time
    (twin_parts.export_step.general_face_shapes): a sheet turned 30 deg about Z and trimmed to
    an X-aligned box, the turned sheet at a second size, a notched and a drilled solid, a half
    cylinder, and a sheet bent across its rows."""
    from twin.parts.cad import write_cad
    from twin_parts.export_step import general_face_shapes

    out = tmp_path_factory.mktemp("general")
    return {name: write_cad(shape, out / f"{name}.step")
            for name, shape in general_face_shapes().items()}
