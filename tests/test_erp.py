"""The ERP convention in code matches SPEC.md's worked table, and round-trips."""

from __future__ import annotations

import re

import numpy as np
from conftest import REPO

from strata.ops.erp import directions_to_erp, erp_angles, erp_pixel_directions, erp_to_directions

ROW = re.compile(r"^\| (\d+)×(\d+) \| \(([-\d.]+), ([-\d.]+)\) \| ([-\d.]+)° \| ([-\d.]+)° \| \(([-\d.]+), ([-\d.]+), ([-\d.]+)\) \|$")


def spec_rows() -> list[tuple[float, ...]]:
    text = (REPO / "shared-formats" / "SPEC.md").read_text(encoding="utf-8")
    return [tuple(float(g) for g in m.groups()) for line in text.splitlines() if (m := ROW.match(line))]


def test_spec_table_matches_the_code() -> None:
    rows = spec_rows()
    assert len(rows) >= 10
    for w, h, u, v, theta, phi, *d in rows:
        t, p = erp_angles(u, v, int(w), int(h))
        assert abs(np.degrees(t) - theta) < 1e-3 and abs(np.degrees(p) - phi) < 1e-3
        np.testing.assert_allclose(erp_to_directions(u, v, int(w), int(h)), d, atol=1e-6)


def test_centre_column_looks_down_minus_z_and_right_is_plus_x() -> None:
    d = erp_pixel_directions(8, 4)
    assert d.shape == (4, 8, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-12)
    assert d[1, 3, 2] < 0 and d[1, 4, 2] < 0  # the centre columns look towards -Z
    assert d[2, 6, 0] > 0.8 and d[0, 0, 1] > 0.9  # column 6 of 8 looks to +X; the top row up


def test_round_trip_pixels() -> None:
    rng = np.random.default_rng(0)
    u, v = rng.uniform(-0.49, 2047.49, 1000), rng.uniform(0, 1023, 1000)
    u2, v2 = directions_to_erp(erp_to_directions(u, v, 2048, 1024), 2048, 1024)
    np.testing.assert_allclose(u2, u, atol=1e-6)
    np.testing.assert_allclose(v2, v, atol=1e-6)


def test_seam_components_join_pieces_across_the_seam_like_a_flood_fill():
    """Against a breadth-first flood fill on the sphere's grid (column W-1 next to column 0), on masks
    whose holes cross the seam in several pieces (the chain that a one-step parent join left split)."""
    from collections import deque

    from strata.ops.erp import seam_components

    def reference(mask):
        h, w = mask.shape
        out = np.zeros((h, w), np.int64)
        label = 0
        for r0, c0 in zip(*np.nonzero(mask)):
            if out[r0, c0]:
                continue
            label += 1
            out[r0, c0] = label
            queue = deque([(r0, c0)])
            while queue:
                r, c = queue.popleft()
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        rr, cc = r + dr, (c + dc) % w
                        if 0 <= rr < h and mask[rr, cc] and not out[rr, cc]:
                            out[rr, cc] = label
                            queue.append((rr, cc))
        return label + 1, out

    def canonical(labels):  # each piece named by its first pixel
        flat = labels.ravel()
        first = {}
        for i, v in enumerate(flat):
            if v and v not in first:
                first[v] = i + 1
        return np.array([first.get(v, 0) for v in flat])

    rng = np.random.default_rng(5)
    chain = np.zeros((12, 24), bool)  # pieces alternating either side of the seam, joined only across it
    for k, r in enumerate(range(0, 12, 2)):
        chain[r:r + 2, (0 if k % 2 else 21):(3 if k % 2 else 24)] = True
    masks = [chain] + [rng.random((16, 32)) < p for p in (0.3, 0.45, 0.55) for _ in range(3)]
    for mask in masks:
        count, labels = seam_components(mask)
        ref_count, ref = reference(mask)
        assert count == ref_count
        assert np.array_equal(canonical(labels), canonical(ref))
    assert seam_components(chain)[0] == 2, "the chain is one hole"
