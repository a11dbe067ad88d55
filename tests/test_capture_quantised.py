"""The colour solve quantises the scene as the bundle stores it without compressing the SPZ stream: the same
values as the round trip through a compressed file (``bundle.io.as_stored``)."""

from __future__ import annotations

import numpy as np

from strata.bundle.io import as_stored
from strata.bundle.splats import Splats
from strata.pipeline.capture import quantised


def test_quantised_equals_the_stored_round_trip():
    rng = np.random.default_rng(5)
    n = 3000
    q = rng.normal(size=(n, 4))
    for sh in (np.zeros((n, 0, 3)), rng.normal(size=(n, 3, 3)) * 0.2):
        s = Splats(rng.normal(size=(n, 3)) * 4, np.exp(rng.normal(size=(n, 3)) - 3), q / np.linalg.norm(q, axis=1, keepdims=True),
                   rng.uniform(-0.2, 1.2, (n, 3)), rng.uniform(0, 1, n), sh)
        fast, slow = quantised(s), as_stored(s, "spz")
        for key in ("positions", "scales", "rotations", "colors", "alphas", "sh"):
            np.testing.assert_array_equal(getattr(fast, key), getattr(slow, key), err_msg=key)
        assert not np.array_equal(fast.positions, s.positions)  # it did quantise
