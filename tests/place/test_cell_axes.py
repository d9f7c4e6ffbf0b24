"""External axes of a cell file ([[axis]]): read, checked with file and line, in SI."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.errors import InputError
from twin.robot.cell_file import read_cell

from helpers import track_axis

TRACK = '[robot]\nname = "irb1200-5-90"\n' + track_axis((-1500, 1500))


def write(tmp_path, text: str):
    path = tmp_path / "cell.toml"
    path.write_text(text)
    return path


def test_a_track_is_read_in_si_with_its_defaults(tmp_path):
    spec = read_cell(write(tmp_path, TRACK + """
[[axis]]
type = "rotary"
name = "table"
pose = "1200,0,0,0,0,0"
travel_deg = [-180, 180]
speed_deg_s = 90
acceleration_deg_s2 = 180
jerk_deg_s3 = 900
"""))
    track, table = spec.axes
    assert spec.axis("robot") is track and spec.axis("part") is table
    assert (track.name, track.carries, track.rapid_name, track.krl_name) == \
        ("track", "robot", "eax_a", "E1")
    assert (track.lower, track.upper, track.speed, track.acceleration) == (-1.5, 1.5, 1.0, 2.0)
    assert track.jerk == pytest.approx(20.0) and track.home == 0.0
    # The track runs along the cell's +Y; the turntable turns about its own centre.
    np.testing.assert_allclose(track.motion(0.25)[:3, 3], [0.0, 0.25, 0.0], atol=1e-12)
    turned = table.motion(math.pi / 2)
    np.testing.assert_allclose(turned @ [1.3, 0.0, 0.0, 1.0], [1.2, 0.1, 0.0, 1.0], atol=1e-12)
    assert (table.carries, table.external_axis, table.rapid_name) == ("part", 2, "eax_b")
    assert table.speed == pytest.approx(math.radians(90))
    assert spec.to_dict()["axes"][0]["travel_mm"] == [-1500.0, 1500.0]


def test_every_problem_of_the_axes_is_reported_with_its_line(tmp_path):
    text = TRACK + """home_mm = 2000
[[axis]]
type = "rotary"
travel_mm = [0, 90]
speed_deg_s = -1
"""
    with pytest.raises(InputError) as err:
        read_cell(write(tmp_path, text))
    message = err.value.message
    for expected in ("line 4: axis 1: home_mm 2000 lies outside travel_mm",
                     "line 11: axis 2: unknown key 'travel_mm' for a rotary axis (that key is "
                     "for the other type)",
                     "line 11: axis 2: travel_deg must be [min, max]",
                     "line 11: axis 2: speed_deg_s must be a number in (0, 3600], got -1",
                     "line 11: axis 2: missing key 'acceleration_deg_s2'"):
        assert expected in message, message


def test_a_linear_axis_carries_the_robot_only(tmp_path):
    with pytest.raises(InputError, match="line 4: axis 1: a linear axis carrying the part is "
                                         "not supported"):
        read_cell(write(tmp_path, TRACK.replace('"linear"', '"linear"\ncarries = "part"')))


def test_a_cell_with_an_axis_is_never_flown_as_if_it_were_not_there(tmp_path):
    from twin.robot.cell import default_cell

    spec = read_cell(write(tmp_path, TRACK.replace("linear", "rotary").replace("_mm", "_deg")
                           .replace('"0,0,0,0,0,90"', '"0,0,0,0,0,0"\ncarries = "part"')))
    with pytest.raises(InputError, match="not flown yet"):
        default_cell(spec=spec)
