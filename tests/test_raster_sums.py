"""The held-out step's products without the matrix (``ops.raster_sums``) against the matrix's products: the
same sums to the bit, float32 (the solve's fast path) and float64 weights, with and without the weight cut."""

from __future__ import annotations

import numpy as np
import pytest

from strata.ops import raster_fast as rf
from strata.ops.raster_sums import weighted_sums_views
from strata.ops.raster_weights import WeightProducts, render_weights_views
from strata.ops.tangent import TangentView, view_rotation


def test_weighted_sums_are_the_weight_matrix_products_to_the_bit() -> None:
    rng = np.random.default_rng(4)
    n = 2500
    pos = rng.normal(size=(n, 3))
    pos = pos / np.linalg.norm(pos, axis=1, keepdims=True) * rng.uniform(1.0, 4.0, (n, 1))
    params = rf.GaussianParams.from_linear(pos, np.exp(rng.normal(size=(n, 3)) * 0.5 - 3.0), rng.normal(size=(n, 4)),
                                           rng.uniform(size=(n, 3)), rng.uniform(0.1, 0.99, n))
    cams = [rf.RasterCamera.from_fov(view_rotation(TangentView(yaw, pitch, 80)), np.zeros(3), 80, w, h)
            for yaw, pitch, w, h in ((0, 0, 61, 45), (100, 20, 40, 40), (-120, -60, 33, 50))]
    values = np.concatenate([params.colors, rng.normal(size=(n, 3))], axis=1)  # a colour and a signed step, as the solve's
    for dtype in (np.float32, np.float64):
        for min_weight in (0.0, 1e-3):
            w, _ = render_weights_views(params, cams, min_weight=min_weight, dtype=dtype)
            a = WeightProducts(w)
            want = np.concatenate([a @ values[:, :3], a @ values[:, 3:]], axis=1)
            got = weighted_sums_views(params, cams, values, min_weight=min_weight, dtype=dtype)
            assert got.shape == want.shape and np.abs(want).max() > 0.1
            np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match="values"):
        weighted_sums_views(params, cams, values[:-1])
