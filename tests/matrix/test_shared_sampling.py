"""The rows of one sampler plan from one sampling (twin.matrix.sampling): kept once, read by the
others, the same sections as sampling again; another input samples again."""

from __future__ import annotations

import numpy as np
import pytest

from twin.matrix.sampling import SharedSampling
from twin.pipeline.session import plan_part
from twin.registry import default_host

PARAMS = {"sampler": {"sections": 5, "points": 15}}


def _plan(folder, seed: int = 0, path: str = "bidirectional"):
    shared = SharedSampling(folder)
    result = plan_part(methods={"sampler": "equal-arc", "path": path}, params=PARAMS,
                       seed=seed, host=shared.host(default_host()))
    return result.plan, shared


def _same_sections(a, b) -> bool:
    return len(a.sections) == len(b.sections) and all(
        np.array_equal(x.points, y.points) and np.array_equal(x.normals, y.normals)
        and np.array_equal(x.origin, y.origin) for x, y in zip(a.sections, b.sections,
                                                                strict=True))


def test_rows_of_one_sampler_sample_once_and_plan_alike(tmp_path):
    alone = plan_part(methods={"sampler": "equal-arc"}, params=PARAMS).plan
    first, sampled = _plan(tmp_path)
    second, read = _plan(tmp_path, path="unidirectional")
    assert len(list(tmp_path.glob("*.npz"))) == 1
    assert _same_sections(first, alone) and _same_sections(second, alone)
    # The second row's sampler time is the first's, as measured where it sampled.
    assert read.seconds == sampled.seconds > 0
    _plan(tmp_path, seed=1)
    assert len(list(tmp_path.glob("*.npz"))) == 2


@pytest.mark.parametrize("spoil", [lambda b: b"not an npz file", lambda b: b"",
                                   lambda b: b[:len(b) // 2]],
                         ids=["garbage", "empty", "truncated"])
def test_an_unreadable_sampling_is_sampled_again(tmp_path, spoil):
    first, _ = _plan(tmp_path)
    (kept,) = tmp_path.glob("*.npz")
    whole = kept.read_bytes()
    kept.write_bytes(spoil(whole))
    again, _ = _plan(tmp_path)
    assert _same_sections(again, first)
    assert kept.read_bytes()[:2] == b"PK" and len(kept.read_bytes()) > len(whole) // 2  # anew
