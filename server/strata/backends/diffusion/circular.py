"""Circular blending (LayerPano3D eq. 3): a panorama-level update as the weighted average of
overlapping patch updates, with the panorama closed into a loop at its left / right edges.

A window k covers rows ``r0 .. r0+ph`` and columns ``c0 .. c0+pw`` of the latent *extended past
its right edge with its leftmost columns*; F_map,k^-1 maps the patch back, column c landing on
c mod w. Each pixel of the result is sum_k W_k * Phi(Z_k) / sum_m W_m over the windows that cover
it, with W_k a per-pixel weight that is largest at the window's centre (so a pixel's value comes
mostly from the windows that see it with the most context). Without the circular extension the
windows stop at the right edge, and the first and last columns are never seen together: the
seam this module's ``seam_metric`` measures.

The same machinery blends denoising updates (scale 1) and tiled VAE decoding (scale = the VAE's
down-sampling factor: a latent tile decodes to a pixel tile ``scale`` times larger).
``blend_windows`` indexes columns modulo w; ``blend_windows_extended`` is the slow reference that
builds the extended latent explicitly and folds it back.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

PatchFn = Callable[[slice, torch.Tensor], torch.Tensor]  # (rows, columns of the latent) -> [B, C', ph*s, pw*s]


@dataclass(frozen=True)
class Windows:
    rows: list[int]  # window top rows
    cols: list[int]  # window left columns (circular: may run past w - pw, wrapping)
    height: int  # ph, latent rows per window
    width: int  # pw, latent columns per window
    total: int  # w, the latent width
    circular: bool  # columns wrap (the latent closed into a loop)

    @property
    def extension(self) -> int:
        """Columns the circular layout reads past the right edge (the leftmost ones again)."""
        return max(0, max(self.cols) + self.width - self.total) if self.circular else 0


def _starts(length: int, window: int, stride: int) -> list[int]:
    if window >= length:
        return [0]
    starts = list(range(0, length - window + 1, stride))
    if starts[-1] != length - window:
        starts.append(length - window)
    return starts


def plan_windows(h: int, w: int, window: int, stride: int, circular: bool, phase: int = 0) -> Windows:
    """Windows of ``window`` x ``window`` latent pixels every ``stride``. Rows never wrap (the poles are
    not neighbours). Circular columns start about every ``stride`` (evenly spread round the loop, so no
    overlap is special) from column ``phase``; the last ones cross the seam; non-circular ones stay inside [0, w)."""
    if window < 1 or stride < 1 or stride > window:
        raise ValueError(f"window {window} / stride {stride}: need 1 <= stride <= window")
    if not 0 <= phase < stride:
        raise ValueError(f"phase {phase}: need 0 <= phase < stride ({stride})")
    ph, pw = min(window, h), min(window, w)
    rows = _starts(h, ph, stride)
    if circular and pw < w:
        n = -(-w // stride)  # windows round the loop, spread evenly (spacing <= stride), every column covered
        cols = [phase + (i * w) // n for i in range(n)]
    else:
        cols = _starts(w, pw, stride)
    return Windows(rows, cols, ph, pw, w, circular and pw < w)


def window_weights(ph: int, pw: int, scale: int = 1, kind: str = "hann",
                   device: torch.device | None = None) -> torch.Tensor:  # [ph*scale, pw*scale] float32, > 0
    """Per-pixel adaptive weight W_k of one window, largest at its centre: "hann" (sin^2, falling to
    nearly 0 at the edges, so a window's content fades in instead of starting with a step),
    "gaussian" (sigma = a quarter of the side; about 0.14 at the edges) or "uniform" (plain averaging,
    the MultiDiffusion default)."""
    if kind == "uniform":
        return torch.ones(ph * scale, pw * scale, device=device)
    if kind not in ("hann", "gaussian"):
        raise ValueError(f"weights: '{kind}' must be 'hann', 'gaussian' or 'uniform'")

    def ramp(n: int) -> torch.Tensor:
        x = (torch.arange(n, dtype=torch.float32, device=device) + 0.5) / n
        if kind == "hann":
            return torch.sin(torch.pi * x) ** 2
        return torch.exp(-0.5 * ((x - 0.5) / 0.25) ** 2)
    return ramp(ph * scale)[:, None] * ramp(pw * scale)[None, :]


def blend_windows(windows: Windows, fn: PatchFn, scale: int = 1, weights: str = "hann") -> torch.Tensor:
    """sum_k W_k Phi(Z_k) / sum_m W_m on the panorama grid; columns of a window are (c0 + j) mod w."""
    out = norm = None
    w = windows.total
    wk = None
    for r0 in windows.rows:
        rows = slice(r0, r0 + windows.height)
        for c0 in windows.cols:
            cols = (torch.arange(c0, c0 + windows.width) % w)
            patch = fn(rows, cols)
            if out is None:
                b, c = patch.shape[:2]
                h_out = (max(windows.rows) + windows.height) * scale
                out = torch.zeros(b, c, h_out, w * scale, dtype=torch.float32, device=patch.device)
                norm = torch.zeros(h_out, w * scale, dtype=torch.float32, device=patch.device)
                wk = window_weights(windows.height, windows.width, scale, weights, patch.device)
            pix_cols = (cols[:, None] * scale + torch.arange(scale)[None, :]).reshape(-1).to(patch.device)
            prow = slice(r0 * scale, (r0 + windows.height) * scale)
            out[:, :, prow].index_add_(3, pix_cols, patch.float() * wk)
            norm[prow].index_add_(1, pix_cols, wk)
    return out / norm


def blend_windows_extended(windows: Windows, fn: PatchFn, scale: int = 1, weights: str = "hann") -> torch.Tensor:
    """Slow reference of ``blend_windows``: accumulate on the explicitly extended grid (w + extension
    columns, the extension being the leftmost columns again), then fold the extension onto the left."""
    w, ext = windows.total, windows.extension
    out = norm = None
    wk = None
    for r0 in windows.rows:
        rows = slice(r0, r0 + windows.height)
        for c0 in windows.cols:
            cols = torch.tensor([(c0 + j) if c0 + j < w else c0 + j - w for j in range(windows.width)])
            patch = fn(rows, cols)
            if out is None:
                b, c = patch.shape[:2]
                h_out = (max(windows.rows) + windows.height) * scale
                out = torch.zeros(b, c, h_out, (w + ext) * scale, dtype=torch.float32, device=patch.device)
                norm = torch.zeros(h_out, (w + ext) * scale, dtype=torch.float32, device=patch.device)
                wk = window_weights(windows.height, windows.width, scale, weights, patch.device)
            prow = slice(r0 * scale, (r0 + windows.height) * scale)
            pcol = slice(c0 * scale, (c0 + windows.width) * scale)
            out[:, :, prow, pcol] += patch.float() * wk
            norm[prow, pcol] += wk
    if ext:  # the extension is the leftmost columns again: fold it back onto them
        out[..., : ext * scale] += out[..., w * scale:]
        norm[:, : ext * scale] += norm[:, w * scale:]
    return out[..., : w * scale] / norm[:, : w * scale]


@dataclass(frozen=True)
class SeamMetric:
    colour_seam: float  # mean |I[:, 0] - I[:, W-1]| over rows and channels (0..255 scale)
    colour_interior: float  # the same between every other pair of neighbouring columns
    gradient_seam: float  # mean |second horizontal difference| at the two columns beside the seam
    gradient_interior: float  # the same at every other column

    @property
    def colour_ratio(self) -> float:
        return self.colour_seam / max(self.colour_interior, 1e-9)

    @property
    def gradient_ratio(self) -> float:
        return self.gradient_seam / max(self.gradient_interior, 1e-9)

    def to_json(self) -> dict:
        return {"colour_seam": round(self.colour_seam, 4), "colour_interior": round(self.colour_interior, 4),
                "colour_ratio": round(self.colour_ratio, 4), "gradient_seam": round(self.gradient_seam, 4),
                "gradient_interior": round(self.gradient_interior, 4), "gradient_ratio": round(self.gradient_ratio, 4)}


def seam_metric(image: np.ndarray,  # [H, W] or [H, W, C], any numeric dtype
                ) -> SeamMetric:
    """How much the wrap seam (between the last and the first column) stands out from the image's own
    column-to-column changes: a seamless panorama has ratios near 1, a visible seam well above 1."""
    a = np.asarray(image, np.float64)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[1] < 4:
        raise ValueError(f"image: expected [H, W(>=4)] or [H, W, C], got {np.shape(image)}")
    step = np.abs(np.roll(a, -1, axis=1) - a).mean(axis=(0, 2))  # step[j] = |I[j+1] - I[j]|, j = W-1 is the seam
    second = np.abs(np.roll(a, -1, axis=1) - 2 * a + np.roll(a, 1, axis=1)).mean(axis=(0, 2))  # at column j
    w = a.shape[1]
    seam_cols = [0, w - 1]
    interior = np.ones(w, bool)
    interior[seam_cols] = False
    return SeamMetric(float(step[-1]), float(step[:-1].mean()), float(second[seam_cols].mean()),
                      float(second[interior].mean()))
