"""Circular blending (LayerPano3D eq. 3) on synthetic latents, the seam metric, and the anchor grid."""

import numpy as np
import pytest
import torch

from strata.backends.diffusion import circular
from strata.backends.diffusion.experiments import smoothing_experiment, tile_decode_experiment
from strata.backends.diffusion.stage1 import ANCHOR_YAWS, initial_grid, project_anchors, split_grid
from strata.ops.erp import erp_pixel_directions


pytestmark = pytest.mark.usefixtures("one_torch_thread")  # conftest: tiny models run on one torch thread


def _patch_fn(latent: torch.Tensor, scale: int = 1):
    """A non-linear, patch-global update (depends on the whole window, as a UNet's would)."""
    def fn(rows: slice, cols: torch.Tensor) -> torch.Tensor:
        z = latent[:, :, rows][..., cols]
        z = torch.tanh(z - z.mean(dim=(2, 3), keepdim=True)) + 0.1 * cols.float()[None, None, None, :]
        return torch.repeat_interleave(torch.repeat_interleave(z, scale, 2), scale, 3)
    return fn


@pytest.mark.parametrize("circ,phase", [(True, 0), (True, 3), (False, 0)])
@pytest.mark.parametrize("scale", [1, 3])
@pytest.mark.parametrize("weights", ["hann", "gaussian", "uniform"])
def test_modular_indexing_matches_the_extended_latent_reference(circ, phase, scale, weights):
    latent = torch.randn(2, 3, 12, 30, generator=torch.Generator().manual_seed(0))
    win = circular.plan_windows(12, 30, 8, 5, circ, phase)
    fast = circular.blend_windows(win, _patch_fn(latent, scale), scale, weights)
    slow = circular.blend_windows_extended(win, _patch_fn(latent, scale), scale, weights)
    assert fast.shape == (2, 3, 12 * scale, 30 * scale)
    torch.testing.assert_close(fast, slow, rtol=1e-5, atol=1e-5)


def test_window_layouts():
    win = circular.plan_windows(8, 32, 8, 4, circular=True)
    assert win.rows == [0] and win.cols == list(range(0, 32, 4))
    assert win.extension == 4  # the last window reads columns 28..35 = 28..31, 0..3
    flat = circular.plan_windows(8, 30, 8, 4, circular=False)
    assert flat.cols[-1] == 22 and flat.extension == 0  # stops at the right edge
    assert circular.plan_windows(20, 40, 8, 6, True).rows == [0, 6, 12]
    with pytest.raises(ValueError, match="stride"):
        circular.plan_windows(8, 32, 4, 6, True)


@pytest.mark.parametrize("circ", [True, False])
def test_identity_update_is_reproduced_exactly(circ):
    """The weights are normalised per pixel: blending copies of the latent gives the latent back."""
    latent = torch.randn(1, 4, 16, 40, generator=torch.Generator().manual_seed(1))
    win = circular.plan_windows(16, 40, 8, 6, circ)
    out = circular.blend_windows(win, lambda r, c: latent[:, :, r][..., c], 1, "hann")
    torch.testing.assert_close(out, latent)


@pytest.mark.parametrize("kind", ["hann", "gaussian"])
def test_weights_peak_at_the_window_centre(kind):
    w = circular.window_weights(8, 8, 2, kind)
    assert w.shape == (16, 16) and (w > 0).all()
    assert w[7:9, 7:9].min() > w[0, 0] * 10
    with pytest.raises(ValueError, match="weights"):
        circular.window_weights(8, 8, 1, "box")


def test_seam_metric_sees_a_cut_and_not_a_periodic_image():
    x = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    periodic = (127 + 100 * np.sin(x))[None, :].repeat(16, 0)
    m = circular.seam_metric(periodic)
    assert 0.5 < m.colour_ratio < 1.6 and m.gradient_ratio < 2.0
    ramp = np.linspace(0, 255, 64)[None, :].repeat(16, 0)  # jumps 255 -> 0 at the seam
    r = circular.seam_metric(ramp)
    assert r.colour_ratio > 50 and r.gradient_ratio > 50
    with pytest.raises(ValueError, match="image"):
        circular.seam_metric(np.zeros((4, 2)))


def test_circular_blending_closes_the_seam_in_denoising():
    """A patch-local smoothing 'denoiser' iterated from noise: with circular windows the last and first
    columns smooth together (seam no worse than the interior); without, they never meet."""
    with_blend = smoothing_experiment(circular_blending=True, steps=16, per_phase=2)  # bench/diffusion_seam.py runs more
    without = smoothing_experiment(circular_blending=False, steps=16, per_phase=2)
    assert with_blend.colour_ratio <= 1.1 and with_blend.gradient_ratio <= 1.25  # one column pair per trial: noise-level
    assert without.colour_ratio > 5.0 * with_blend.colour_ratio and without.gradient_ratio > 5.0 * with_blend.gradient_ratio


def test_circular_tiled_decoding_closes_the_seam():
    """Each tile decoded by a decoder with its own offset (a tile-global statistic, as a VAE decoder's
    group norms are): blended circular tiles leave no seam, tiles that stop at the edge do."""
    with_blend = tile_decode_experiment(circular_blending=True)
    without = tile_decode_experiment(circular_blending=False)
    assert with_blend.colour_ratio <= 1.35 and with_blend.gradient_ratio <= 1.2  # one column pair per trial: noise-level
    assert without.colour_ratio > 5.0 * with_blend.colour_ratio and without.gradient_ratio > 5.0 * with_blend.gradient_ratio


def test_anchor_grid_initialisation_and_split():
    rng = np.random.default_rng(3)
    grid = initial_grid(64, 4, 4, rng)
    assert grid.shape == (64, 64, 3) and grid.dtype == np.uint8
    assert (grid[30:34] == 255).all() and (grid[:, 30:34] == 255).all()  # the white cross
    cells = split_grid(grid, 4)
    assert [c.shape for c in cells] == [(30, 30, 3)] * 4
    assert not any((c == 255).all(axis=2).all(axis=1).any() for c in cells)  # no full white row left in a cell
    assert grid[:30, :30].std() > 20  # coloured noise, not flat
    assert len(np.unique(grid[:30, :30].reshape(-1, 3), axis=0)) > 500


def test_anchors_land_at_their_azimuths():
    """Anchor i is the 60° view at azimuth ANCHOR_YAWS[i]: its centre pixel lands on that longitude."""
    views = [np.full((32, 32, 3), 40 * (i + 1), np.uint8) for i in range(4)]
    erp, known = project_anchors(views, 256)
    h, w = known.shape
    d = erp_pixel_directions(w, h)
    lon = np.degrees(np.arctan2(d[..., 0], -d[..., 2]))
    lat = np.degrees(np.arcsin(d[..., 1]))
    for i, yaw in enumerate(ANCHOR_YAWS):
        at = (np.abs(((lon - yaw + 180) % 360) - 180) < 20) & (np.abs(lat) < 20)
        assert known[at].all() and (erp[at] == 40 * (i + 1)).all()
    assert not known[np.abs(lat) > 45].any()  # 60° views at 0° elevation reach at most ~39° at their corners
    gap = (np.abs(((lon - 45 + 180) % 360) - 180) < 5) & (np.abs(lat) < 10)
    assert not known[gap].any()  # the 45° gaps are for the horizon views
