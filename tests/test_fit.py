"""The fitting stage: its loss against scikit-image's SSIM, Adam against torch's, the schedule (frozen
layers, the selector's re-activated Gaussians, pruning, densification) on small synthetic layers,
and the gsplat path against the CPU step (GPU only)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from skimage.metrics import structural_similarity

from strata.bundle.splats import Splats
from strata.ops import raster_fast as rf
from strata.ops.erp import erp_pixel_directions
from strata.ops.selector import blocking_gaussians
from strata.pipeline.errors import StageError
from strata.pipeline.fit import Adam, FitConfig, FitState, _concat, cpu_step, fit_layer, fit_lifted, gsplat_available, l1_dssim


def test_dssim_matches_scikit_image_inside_the_border():
    rng = np.random.default_rng(0)
    a = rng.uniform(size=(40, 48, 3))
    b = np.clip(a + rng.normal(0, 0.1, size=a.shape), 0, 1)
    loss = l1_dssim(torch.tensor(a), torch.tensor(b), lam=1.0, weight=torch.tensor(np.pad(np.ones((30, 38)), 5)))
    _, full = structural_similarity(a, b, channel_axis=2, data_range=1.0, gaussian_weights=True, sigma=1.5,
                                    use_sample_covariance=False, full=True)
    assert float(loss) == pytest.approx(1 - full[5:-5, 5:-5].mean(), abs=1e-6)
    l1 = l1_dssim(torch.tensor(a), torch.tensor(b), lam=0.0)
    assert float(l1) == pytest.approx(np.abs(a - b).mean(), rel=1e-9)


def test_adam_matches_torch_on_the_rows_it_steps():
    rng = np.random.default_rng(1)
    n = 7
    p = rf.GaussianParams(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 4)), rng.normal(size=(n, 3)), rng.normal(size=n))
    ref = {k: torch.tensor(getattr(p, k).copy(), requires_grad=True) for k in ("means", "log_scales", "quats", "colors", "opacity_logits")}
    lrs = {"means": 0.01, "log_scales": 0.02, "quats": 0.003, "colors": 0.05, "opacity_logits": 0.1}
    opt = torch.optim.Adam([{"params": [t], "lr": lrs[k]} for k, t in ref.items()], eps=1e-15)
    mine = Adam(p, dict(lrs), eps=1e-15)
    rows = np.arange(n)
    for _ in range(5):
        grads = {k: rng.normal(size=getattr(p, k).shape) for k in ref}
        mine.step(p, grads, rows)
        for k, t in ref.items():
            t.grad = torch.tensor(grads[k])
        opt.step()
    for k, t in ref.items():
        np.testing.assert_allclose(getattr(p, k), t.detach().numpy(), rtol=1e-10, atol=1e-12, err_msg=k)
    # a step on some rows leaves the others (values and moments) as they were
    before = {k: getattr(p, k).copy() for k in ref}
    moments = {k: mine.m[k].copy() for k in ref}
    rows = np.array([1, 4])
    mine.step(p, {k: rng.normal(size=(2,) + getattr(p, k).shape[1:]) for k in ref}, rows)
    others = np.setdiff1d(np.arange(n), rows)
    for k in ref:
        np.testing.assert_array_equal(getattr(p, k)[others], before[k][others])
        np.testing.assert_array_equal(mine.m[k][others], moments[k][others])
        assert np.all(getattr(p, k)[rows] != before[k][rows])


def _wall_layer(w: int, h: int, depth: float, colour, rows: slice, jitter: float, rng) -> tuple[Splats, np.ndarray, np.ndarray]:
    """One Gaussian per ERP pixel in ``rows`` on a sphere of radius ``depth``; -> splats, the layer's ERP rgb, its own mask."""
    dirs = erp_pixel_directions(w, h)
    mask = np.zeros((h, w), bool)
    mask[rows] = True
    pts = dirs[mask] * depth
    foot = depth * np.pi / h
    lat = np.pi / 2 - np.pi * (np.nonzero(mask)[0] + 0.5) / h
    s = np.stack([foot * np.maximum(np.cos(lat), 0.2), np.full(len(pts), foot), np.full(len(pts), foot * 0.2)], 1) * 0.8
    # orientation: x east, y north, z along the ray (the frame does not have to be exact for the test)
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (len(pts), 1)) + rng.normal(0, 0.05, (len(pts), 4))
    cols = np.clip(np.asarray(colour, float) + rng.normal(0, jitter, (len(pts), 3)), 0, 1)
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[mask] = (np.asarray(colour) * 255).astype(np.uint8)
    return Splats(pts, s, quats, cols, np.full(len(pts), 0.9)), rgb, mask


def test_fitting_lowers_the_loss_and_freezes_earlier_layers_but_the_selectors():
    rng = np.random.default_rng(2)
    w, h = 64, 32
    base, rgb0, _ = _wall_layer(w, h, 8.0, (0.3, 0.5, 0.7), slice(0, h), 0.15, rng)  # a noisy background
    rgb0[:] = (np.array([0.3, 0.5, 0.7]) * 255).astype(np.uint8)
    fg, rgb1_fg, own1 = _wall_layer(w, h, 3.0, (0.9, 0.4, 0.1), slice(12, 20), 0.15, rng)  # a band in front
    rgb1 = rgb0.copy()
    rgb1[own1] = rgb1_fg[own1]
    depth1 = np.where(own1, 3.0, np.inf).astype(np.float32)
    depth0 = np.full((h, w), 8.0, np.float32)
    config = FitConfig(iterations=18, view_size=32, plateau_tol=0.0, densify=False, seed=0)
    before0 = base.colors.copy()
    fitted, reports = fit_lifted([base, fg], [rgb0, rgb1], [depth0, depth1], [np.ones((h, w), bool), own1], config)
    assert reports[0]["iterations"] == 18 and reports[0]["loss_last"] < 0.8 * reports[0]["loss_first"]
    assert reports[0]["backend"] == reports[1]["backend"] == "cpu"  # the default backend, recorded
    assert reports[1]["loss_last"] < reports[1]["loss_first"]
    assert reports[1]["selector_active"] == 0  # nothing of layer 0 is in front of the band (it is all farther)
    assert fitted[0].count == base.count and fitted[1].count == fg.count
    assert np.abs(fitted[0].colors - before0).max() > 0.01  # layer 0 was fitted in its own turn


def test_selector_gaussians_are_optimised_and_transparent_ones_pruned():
    """An earlier Gaussian in front of the new layer's points, which the new layer's panorama does not show,
    is re-activated by the selector and faded (or pruned); with the selector off it stays as it was."""
    rng = np.random.default_rng(3)
    w, h = 64, 32
    base, rgb0, _ = _wall_layer(w, h, 8.0, (0.3, 0.5, 0.7), slice(0, h), 0.0, rng)
    fg, rgb1_fg, own1 = _wall_layer(w, h, 4.0, (0.9, 0.4, 0.1), slice(12, 20), 0.0, rng)
    # a blocker: a big dark Gaussian of the *background* layer, nearer than the band (a stretched edge, say)
    d = erp_pixel_directions(w, h)[16, 8]
    blocker = Splats(d[None] * 2.5, np.full((1, 3), 0.15), np.array([[0, 0, 0, 1.0]]), np.zeros((1, 3)), np.array([0.95]))
    base = Splats(*(np.concatenate([getattr(base, k), getattr(blocker, k)]) for k in ("positions", "scales", "rotations", "colors", "alphas")))
    rgb1 = rgb0.copy()
    rgb1[own1] = rgb1_fg[own1]
    depth1 = np.where(own1, 4.0, np.inf).astype(np.float32)
    depth0 = np.full((h, w), 8.0, np.float32)
    config = FitConfig(iterations=36, view_size=32, plateau_tol=0.0, densify=False, lr_opacity=0.3, prune_opacity=0.05, seed=0)
    for selector in (True, False):
        cfg = FitConfig(**{**config.__dict__, "selector": selector})
        state = FitState(rf.GaussianParams.from_linear(base.positions, base.scales, base.rotations, base.colors, base.alphas),
                         np.zeros(base.count, np.int64))
        active = blocking_gaussians(state.params.means, np.exp(state.params.log_scales), depth1, own1, refine=False) if selector \
            else np.zeros(base.count, bool)
        assert active[-1] == selector  # the blocker is found
        new = rf.GaussianParams.from_linear(fg.positions, fg.scales, fg.rotations, fg.colors, fg.alphas)
        state.params = _concat(state.params, new)
        state.layer = np.concatenate([state.layer, np.ones(fg.count, np.int64)])
        active = np.concatenate([active, np.zeros(fg.count, bool)])
        before = state.params.means[:base.count].copy()
        report = fit_layer(state, 1, rgb1, active, cfg)
        near = np.all(np.isclose(state.params.means, blocker.positions[0], atol=0.3), axis=1) & (state.layer == 0)
        opacity = 1 / (1 + np.exp(-state.params.opacity_logits[near]))
        if selector:  # optimised: faded (or pruned once transparent)
            assert report["selector_active"] >= 1
            assert report["selector_removed"] >= 1 or opacity.max() < 0.5
        else:
            assert report["selector_active"] == 0 and opacity.max() == pytest.approx(0.95)
            np.testing.assert_array_equal(state.params.means[:base.count][state.layer[:base.count] == 0], before)  # frozen


def test_densify_adds_bounded_gaussians_where_the_loss_says():
    rng = np.random.default_rng(4)
    w, h = 64, 32
    base, rgb0, _ = _wall_layer(w, h, 8.0, (0.3, 0.5, 0.7), slice(0, h), 0.0, rng)
    # half as many Gaussians as pixels on a striped target: the fit wants more
    keep = np.arange(base.count) % 2 == 0
    base = base.subset(np.flatnonzero(keep))
    stripes = rgb0.copy()
    stripes[:, ::2] = 255
    config = FitConfig(iterations=12, view_size=32, plateau_tol=0.0, densify=True, densify_at=0.5, densify_grad=0.0,
                       densify_max=0.1, seed=0)
    fitted, reports = fit_lifted([base], [stripes], [np.full((h, w), 8.0, np.float32)], [np.ones((h, w), bool)], config)
    added = reports[0]["densified"]
    assert 0 < added <= int(0.1 * base.count)
    assert fitted[0].count == base.count + added - reports[0]["pruned"]


def test_bad_config_names_the_field():
    for config, field in ((FitConfig(view_size=4), "fit.view_size"), (FitConfig(backend="metal"), "fit.backend"),
                          (FitConfig(iterations=-1), "fit.iterations"), (FitConfig(densify_max=2.0), "fit.densify_max")):
        with pytest.raises(StageError, match=f"^{field}: ") as err:
            config.validate()
        assert err.value.field == field


def test_layers_of_different_sizes_name_the_layer():
    rng = np.random.default_rng(4)
    w, h = 64, 32
    base, rgb0, _ = _wall_layer(w, h, 8.0, (0.3, 0.5, 0.7), slice(0, h), 0.0, rng)
    depth = [np.full((h, w), 8.0, np.float32), np.full((h // 2, w // 2), 3.0, np.float32)]  # layer 1's depth at half size
    own = [np.ones((h, w), bool), np.ones((h // 2, w // 2), bool)]
    with pytest.raises(StageError, match=r"^depth\[1\]: shape \(16, 32\) differs from rgb\[1\]'s \(32, 64\)") as err:
        fit_lifted([base, base], [rgb0, rgb0], depth, own, FitConfig(iterations=1, view_size=32, densify=False))
    assert err.value.field == "depth[1]"


@pytest.mark.skipif(not gsplat_available(), reason="needs CUDA and gsplat")
def test_gsplat_step_matches_the_cpu_step():
    from strata.pipeline.fit import gsplat_step
    rng = np.random.default_rng(5)
    n = 400
    p = rf.GaussianParams(rng.normal(size=(n, 3)) * 0.8 + [0, 0, -3], rng.normal(-2.5, 0.3, (n, 3)), rng.normal(size=(n, 4)),
                          rng.uniform(0, 1, (n, 3)), rng.normal(0, 1, n))
    cam = rf.RasterCamera.from_fov(np.eye(3), np.zeros(3), 60.0, 64, 64)
    target = rng.uniform(size=(64, 64, 3)).astype(np.float32)
    a, b = cpu_step(p, cam, target, 0.2), gsplat_step(p, cam, target, 0.2)
    assert a.loss == pytest.approx(b.loss, rel=2e-2)
    for name in ("means", "colors", "opacity_logits"):
        ga, gb = getattr(a.grads, name), getattr(b.grads, name)
        cos = (ga * gb).sum() / (np.linalg.norm(ga) * np.linalg.norm(gb))
        assert cos > 0.9, name


def test_missing_mean2d_gradient_is_zero_only_with_nothing_in_view():
    """gsplat's means2d gradient feeds densification: absent with Gaussians drawn it is an error, not zeros."""
    from strata.pipeline.fit import gsplat_mean2d
    grad = torch.arange(12, dtype=torch.float32).reshape(1, 6, 2)
    np.testing.assert_array_equal(gsplat_mean2d(grad, torch.ones(1, 6, dtype=torch.int32), 6), grad[0].numpy())
    assert not gsplat_mean2d(None, torch.zeros(1, 6, 2, dtype=torch.int32), 6).any()  # nothing reached the view
    radii = torch.zeros(1, 6, 2, dtype=torch.int32)
    radii[0, 3] = 2
    with pytest.raises(RuntimeError, match="^fit.backend: gsplat gave no means2d gradient with 1 Gaussians in view"):
        gsplat_mean2d(None, radii, 6)


def test_the_report_names_the_backend_that_ran():
    from strata.pipeline.fit import backend_name, gsplat_step, step_for
    assert backend_name(cpu_step) == "cpu" and backend_name(gsplat_step) == "gsplat"
    assert backend_name(step_for(FitConfig(backend="auto"))) == ("gsplat" if gsplat_available() else "cpu")
