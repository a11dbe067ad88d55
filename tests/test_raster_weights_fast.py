"""The colour solve's fast paths against their references: the one-walk weights (arena, placed rows) against
the two-walk path and the rasteriser, the compiled products against scipy's, the renumbered columns against
the original ones, and the whole solve (float32 weights, compiled products) against its scipy/float64 path."""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

from strata.ops import raster_fast as rf
from strata.ops.raster_weights import (ScipyWeightProducts, WeightProducts, conjugate_gradients, render_weights, render_weights_views,
                                      seen_columns)
from strata.ops.tangent import TangentView, view_rotation
from strata.pipeline.capture import CaptureSolveConfig, _conjugate_gradients_reference, solve_colors


def _cloud(n: int, seed: int) -> rf.GaussianParams:
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3))
    pos = pos / np.linalg.norm(pos, axis=1, keepdims=True) * rng.uniform(1.0, 4.0, (n, 1))  # all round the origin
    return rf.GaussianParams.from_linear(pos, np.exp(rng.normal(size=(n, 3)) * 0.5 - 3.0), rng.normal(size=(n, 4)),
                                         rng.uniform(size=(n, 3)), rng.uniform(0.1, 0.99, n))


def _cams() -> list[rf.RasterCamera]:
    return [rf.RasterCamera.from_fov(view_rotation(TangentView(yaw, pitch, 80)), np.zeros(3), 80, w, h)
            for yaw, pitch, w, h in ((0, 0, 61, 45), (100, 20, 40, 40), (-120, -60, 33, 50))]


def test_one_walk_weights_equal_two_walks_and_the_rasteriser() -> None:
    params, cams = _cloud(3000, 0), _cams()
    for min_weight in (0.0, 1e-3):
        arena, t_arena = render_weights_views(params, cams, min_weight=min_weight)
        twice, t_twice = render_weights_views(params, cams, min_weight=min_weight, capacity=0)  # every tile walks twice
        assert arena.nnz == twice.nnz > 0
        assert np.array_equal(arena.indptr, twice.indptr) and np.array_equal(arena.indices, twice.indices)  # same order too
        assert np.array_equal(arena.data, twice.data)
        rows = 0
        for cam, t_a, t_b in zip(cams, t_arena, t_twice):
            size = cam.width * cam.height
            one, t_one = render_weights(params, cam, min_weight=min_weight)
            assert abs(one - arena[rows:rows + size]).max() == 0.0 and np.array_equal(t_one, t_a) and np.array_equal(t_a, t_b)
            if min_weight == 0.0:
                want = rf.render(params, cam)
                assert np.abs((one @ params.colors).reshape(cam.height, cam.width, 3) - want.rgb).max() < 1e-12
                assert np.abs(1 - t_one - want.alpha).max() < 1e-12
            rows += size
    f32, _ = render_weights_views(params, cams, dtype=np.float32)
    f64, _ = render_weights_views(params, cams)
    assert f32.dtype == np.float32 and np.abs(f32.data - f64.data).max() < 1e-7


def _random_csr(rows: int, cols: int, dtype, seed: int) -> sp.csr_matrix:
    rng = np.random.default_rng(seed)
    m = sp.random(rows, cols, density=0.02, random_state=seed, format="csr", dtype=np.float64)
    m.data = rng.uniform(0, 1, m.nnz)
    return m.astype(dtype)


def test_compiled_products_equal_scipy() -> None:
    rng = np.random.default_rng(1)
    for dtype in (np.float64, np.float32):
        m = _random_csr(900, 300, dtype, 2)
        fast, ref = WeightProducts(m, parts=3), ScipyWeightProducts(m)
        x, y = rng.normal(size=(300, 3)), rng.normal(size=(900, 3))
        for got, want in ((fast.normal(x), ref.normal(x)), (fast.transpose(y), ref.transpose(y)), (fast @ x, ref @ x),
                          *zip(fast.column_sums(), ref.column_sums())):
            assert np.abs(got - want).max() <= 1e-10 * max(1.0, np.abs(want).max())
        assert np.abs(ref.normal(x) - m.astype(np.float64).T @ (m.astype(np.float64) @ x)).max() < 1e-10


def test_seen_columns_renumbered_give_the_same_products() -> None:
    m = _random_csr(200, 400, np.float64, 3)
    m = sp.csr_matrix(m.multiply(np.arange(400)[None, :] % 3 != 0))  # a third of the columns never stored
    m.eliminate_zeros()
    out, cols = seen_columns(m)
    assert out.shape[1] == len(cols) == len(np.unique(m.indices)) and set(cols) == set(m.indices)
    first = out.indices[np.r_[0, np.flatnonzero(np.diff(np.maximum.accumulate(out.indices))) + 1]]
    assert np.array_equal(first, np.arange(len(cols)))  # numbered in the order the rows first meet them
    x = np.random.default_rng(4).normal(size=(400, 3))
    assert np.abs(out @ x[cols] - m @ x).max() < 1e-12


def test_the_fast_solve_matches_its_scipy_float64_reference() -> None:
    h, w = 64, 128
    rng = np.random.default_rng(5)
    pano = np.clip(rng.normal(128, 40, (h, w, 3)), 0, 255).astype(np.uint8)
    from strata.eval.baseline import lift_erp_pixels
    scene = lift_erp_pixels(pano, np.full((h, w), 3.0))
    scene = dataclasses.replace(scene, colors=np.clip(scene.colors + rng.normal(0, 0.05, scene.colors.shape), 0, 1).astype(np.float32))
    config = CaptureSolveConfig(max_size=64)
    fast, rep_fast = solve_colors(scene, pano, config)
    ref, rep_ref = solve_colors(scene, pano, config, reference=True)
    assert rep_fast["weights"] == rep_ref["weights"] and rep_fast["solved"] == rep_ref["solved"] > 0
    assert rep_ref["rms_after"] < rep_ref["rms_before"]
    assert np.abs(fast - ref).max() < 2e-4  # float32 weights: the solution moves by far less than a colour level
    assert abs(rep_fast["rms_after"] - rep_ref["rms_after"]) < 0.01 and abs(rep_fast["step"] - rep_ref["step"]) < 1e-3


def test_fused_conjugate_gradients_follow_the_numpy_loop() -> None:
    m = _random_csr(900, 300, np.float32, 6)
    a = WeightProducts(m, parts=2)
    _, d = a.column_sums()
    lam = 0.5 * d + 1e-3
    precond = 1.0 / (d + lam)
    b = np.random.default_rng(7).normal(size=(300, 3))
    for iterations, tol in ((80, 1e-8), (3, 1e-8)):
        fast, it_fast = conjugate_gradients(a, lam, precond, b, np.zeros((300, 3)), iterations, tol)
        ref, it_ref = _conjugate_gradients_reference(a, lam, precond, b, np.zeros((300, 3)), iterations, tol)
        assert it_fast == it_ref and np.abs(fast - ref).max() < 1e-9
    exact = np.linalg.solve(m.astype(np.float64).T @ m.astype(np.float64) + np.diag(lam), b)
    assert np.abs(fast - exact).max() > 1e-6  # 3 iterations: not there yet
    full, _ = conjugate_gradients(a, lam, precond, b, np.zeros((300, 3)), 80, 1e-10)
    assert np.abs(full - exact).max() < 1e-6


def test_a_small_arena_bound_gives_the_same_weights(monkeypatch) -> None:
    import strata.ops.raster_weights as rw
    params, cams = _cloud(3000, 8), _cams()
    want, _ = render_weights_views(params, cams, min_weight=1e-3)
    monkeypatch.setattr(rw, "ARENA_PAIRS", 300)  # a few pairs a tile: most tiles walk twice
    got, _ = render_weights_views(params, cams, min_weight=1e-3)
    assert np.array_equal(got.indptr, want.indptr) and np.array_equal(got.indices, want.indices) and np.array_equal(got.data, want.data)


def test_a_scene_no_view_sees_keeps_its_colours() -> None:
    from strata.bundle.splats import Splats
    n = 20
    inside = Splats(np.full((n, 3), 0.001, np.float32), np.full((n, 3), 1e-4, np.float32),  # nearer than the near plane
                    np.tile(np.array([0, 0, 0, 1], np.float32), (n, 1)), np.full((n, 3), 0.3, np.float32), np.full(n, 0.5, np.float32))
    pano = np.full((32, 64, 3), 100, np.uint8)
    for reference in (False, True):
        colors, report = solve_colors(inside, pano, CaptureSolveConfig(max_size=32), reference=reference)
        assert report["solved"] == 0 and report["weights"] == 0 and np.allclose(colors, 0.3)
