"""One wording of what the twin found wrong, for the program exporter and the matrix alike."""

from __future__ import annotations

from types import SimpleNamespace

from twin.matrix.run_one import _fill_simulation, _Row
from twin.pipeline.simulate import problems


def _report(unreachable=(), collisions=(), transits=()):
    return {"unreachable": list(unreachable), "collisions": list(collisions),
            "unplanned_transits": list(transits), "cycle_time_s": 21.0,
            "reachable_fraction": 0.9}


FAR = {"reason": "out of reach"}
LIMIT = {"reason": "joint limit"}
HIT = {"bodies": ["scanner", "link_4"], "min_clearance_mm": -3.5}
NEAR = {"bodies": ["part", "link_5"], "min_clearance_mm": 1.25}


def test_a_clean_flight_has_no_problems():
    assert problems(_report()) == {}


def test_each_kind_is_named_with_its_count_and_worst_case():
    found = problems(_report([FAR, LIMIT, FAR], [NEAR, HIT], [[3, 4]]))
    assert found == {
        "unreachable": "3 unreachable pose(s) or run(s) of samples (joint limit, out of reach)",
        "collision": "2 collision run(s) (worst scanner / link_4, clearance -3.5 mm)",
        "transit": "1 transit(s) it cannot plan"}
    assert list(found) == ["unreachable", "collision", "transit"]


def test_a_matrix_row_gives_the_same_words_under_its_statuses():
    row = _Row(SimpleNamespace(ident={}))
    report = _report([FAR], [HIT], [[0, 1]])
    _fill_simulation(row, report)
    found = problems(report)
    assert row.status == "unreachable"
    assert row.reasons == [f"{found['unreachable']} and {found['transit']}", found["collision"]]
    only_hit = _Row(SimpleNamespace(ident={}))
    _fill_simulation(only_hit, _report(collisions=[HIT]))
    assert (only_hit.status, only_hit.reasons) == ("collision", [found["collision"]])
