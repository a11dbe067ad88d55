"""The lift's sparse-cell filter counts cells with one packed int64 key per row: the same counts as
``np.unique(axis=0)`` (the reference), negative depth bins, ties and a single row included."""

from __future__ import annotations

import numpy as np

from strata.ops import lift
from strata.ops.lift import cell_counts, cell_counts_reference, stretched_points


def test_cell_counts_equal_the_row_unique_reference() -> None:
    rng = np.random.default_rng(0)
    for n, hi in ((1, 3), (500, 4), (20_000, 40)):
        cells = np.stack([rng.integers(0, hi, n), rng.integers(0, hi, n), rng.integers(-hi, hi, n)], 1).astype(np.int64)
        got, want = cell_counts(cells), cell_counts_reference(cells)
        assert np.array_equal(got, want) and got.sum() >= n
    assert len(cell_counts(np.zeros((0, 3), np.int64))) == 0


def test_stretched_points_unchanged_by_the_packed_counts(monkeypatch) -> None:
    rng = np.random.default_rng(1)
    depth = np.exp(rng.normal(1.0, 0.8, (48, 96))).astype(np.float32)
    mask = rng.uniform(size=depth.shape) > 0.2
    fast, fast_report = stretched_points(depth, mask)
    monkeypatch.setattr(lift, "cell_counts", cell_counts_reference)
    ref, ref_report = stretched_points(depth, mask)
    assert np.array_equal(fast, ref) and fast_report == ref_report and 0 < fast.sum() < mask.sum()
