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
