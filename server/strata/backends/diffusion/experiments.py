"""Synthetic-latent experiments of circular blending (the ablation of LayerPano3D's Fig. 9 as numbers),
shared by the tests and ``bench/diffusion_seam.py``: no model, so what they measure is the blending."""

from __future__ import annotations

import torch

from . import circular


def _patch_blur(z: torch.Tensor) -> torch.Tensor:  # [B, C, h, w] -> same; sees only the patch
    k = torch.tensor([0.25, 0.5, 0.25])
    kernel = (k[:, None] * k[None, :])[None, None].repeat(z.shape[1], 1, 1, 1)
    return torch.nn.functional.conv2d(torch.nn.functional.pad(z, (1, 1, 1, 1), mode="replicate"), kernel, groups=z.shape[1])


def _mean_metric(metrics: list[circular.SeamMetric]) -> circular.SeamMetric:
    return circular.SeamMetric(*(sum(getattr(m, f) for m in metrics) / len(metrics)
                                 for f in ("colour_seam", "colour_interior", "gradient_seam", "gradient_interior")))


def smoothing_experiment(circular_blending: bool, steps: int = 24, h: int = 8, w: int = 64, window: int = 8,
                         stride: int = 4, per_phase: int = 4) -> circular.SeamMetric:
    """Denoising stand-in: white-noise latents, each step a patch-local blur (the patch's own context
    only, like a UNet on a window) blended across windows by eq. 3. -> the seam metric of the result,
    averaged over ``per_phase`` seeds at each window phase 0..stride-1 (so the seam sits at every
    position relative to the windows, as interior columns do)."""
    found = []
    for phase in range(stride if circular_blending else 1):
        z = torch.randn(per_phase, 4, h, w, generator=torch.Generator().manual_seed(phase))
        win = circular.plan_windows(h, w, window, stride, circular_blending, phase=phase)
        for _ in range(steps):
            current = z
            z = circular.blend_windows(win, lambda rows, cols: _patch_blur(current[:, :, rows][..., cols]), 1)
        found += [circular.seam_metric(sample.permute(1, 2, 0).numpy()) for sample in z]
    return _mean_metric(found)


def tile_decode_experiment(circular_blending: bool, h: int = 16, w: int = 64, tile: int = 8, stride: int = 6,
                           scale: int = 4, trials: int = 12) -> circular.SeamMetric:
    return _mean_metric([_tile_decode_trial(circular_blending, h, w, tile, stride, scale, t) for t in range(trials)])


def _tile_decode_trial(circular_blending: bool, h: int, w: int, tile: int, stride: int, scale: int, seed: int) -> circular.SeamMetric:
    """Tiled decoding stand-in: a smooth, horizontally periodic latent; each tile "decoded" (bilinear
    up-sampling) with an offset of its own, as tiles decoded separately differ in their global
    statistics. -> the seam metric of the blended image, averaged over ``trials`` seeds and phases."""
    g = torch.Generator().manual_seed(seed)
    u = torch.arange(w, dtype=torch.float32) * (2 * torch.pi / w)
    v = torch.linspace(0, 1, h)
    # a random periodic field (random phases, so no column is special on average) varying down the rows
    freq = torch.arange(1, 4, dtype=torch.float32)
    amp = torch.rand(3, 3, generator=g) / freq
    phi = torch.rand(3, 3, generator=g) * 2 * torch.pi
    rows = torch.sin(u[None, None, :] * freq[None, :, None] + phi[:, :, None]) * amp[:, :, None]  # [C, K, w]
    latent = (rows.sum(1)[:, None, :] + v[None, :, None])[None]  # [1, 3, h, w]
    tiles = circular.plan_windows(h, w, tile, stride, circular_blending, phase=seed % stride if circular_blending else 0)
    offsets: dict[tuple[int, int], float] = {}

    def decode(rows: slice, cols: torch.Tensor) -> torch.Tensor:
        key = (rows.start, int(cols[0]))
        if key not in offsets:
            offsets[key] = float(torch.randn(1, generator=g)) * 0.3
        patch = latent[:, :, rows][..., cols]
        up = torch.nn.functional.interpolate(patch, scale_factor=scale, mode="bilinear", align_corners=False)
        return up + offsets[key]
    image = circular.blend_windows(tiles, decode, scale)
    return circular.seam_metric(image[0].permute(1, 2, 0).numpy())
