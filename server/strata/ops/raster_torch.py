"""A dense, differentiable torch twin of ``strata.ops.rasterize_reference`` for small scenes.

Every (pixel, Gaussian) pair is evaluated (no tiles): the slow path that the compiled rasteriser's
gradients (``strata.ops.raster_fast``) and the gsplat path are checked against with autograd.
The discrete choices (which Gaussians are visible, each one's pixel box, the alpha floor, where
T falls below 1e-4) are made exactly as the reference makes them and carry no gradient.
"""

from __future__ import annotations

import numpy as np
import torch

from .rasterize_reference import ALPHA_MAX, ALPHA_MIN, FRUSTUM_CLAMP, LOW_PASS, MAX_RADIUS, SMALL_RADIUS, T_MIN


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:  # [N, 4] xyzw (any length) -> [N, 3, 3]
    q = q / q.norm(dim=1, keepdim=True)
    x, y, z, w = q.unbind(1)
    return torch.stack([
        torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def render_dense(means: torch.Tensor,  # [N, 3] metres
                 log_scales: torch.Tensor,  # [N, 3]
                 quats: torch.Tensor,  # [N, 4] xyzw
                 colors: torch.Tensor,  # [N, 3] base colour
                 opacity_logits: torch.Tensor,  # [N]
                 cam_rotation: np.ndarray, cam_position: np.ndarray, focal: float, width: int, height: int,
                 background=(0.0, 0.0, 0.0), near: float = 0.05) -> tuple[torch.Tensor, torch.Tensor]:
    """-> rgb [H, W, 3], alpha [H, W]."""
    dt = means.dtype
    wc = torch.as_tensor(np.asarray(cam_rotation).T, dtype=dt)
    pc = (means - torch.as_tensor(cam_position, dtype=dt)) @ wc.T
    z = -pc[:, 2]
    zs = torch.where(z > near, z, torch.ones_like(z))
    u = width / 2 + focal * pc[:, 0] / zs
    v = height / 2 - focal * pc[:, 1] / zs
    m = quaternion_to_matrix(quats) * torch.exp(log_scales)[:, None, :]
    cov_cam = wc @ (m @ m.transpose(1, 2)) @ wc.T
    lim_x, lim_y = FRUSTUM_CLAMP * (width / 2) / focal, FRUSTUM_CLAMP * (height / 2) / focal
    tx = torch.clamp(pc[:, 0] / zs, -lim_x, lim_x) * zs
    ty = torch.clamp(pc[:, 1] / zs, -lim_y, lim_y) * zs
    zero = torch.zeros_like(zs)
    j = torch.stack([torch.stack([focal / zs, zero, focal * tx / zs**2], -1),
                     torch.stack([zero, -focal / zs, -focal * ty / zs**2], -1)], 1)
    cov2 = j @ cov_cam @ j.transpose(1, 2) + LOW_PASS * torch.eye(2, dtype=dt)
    c00, c01, c11 = cov2[:, 0, 0], cov2[:, 0, 1], cov2[:, 1, 1]
    det = c00 * c11 - c01 * c01
    opacity = torch.sigmoid(opacity_logits)
    with torch.no_grad():  # the discrete choices, as the reference makes them
        lam = 0.5 * (c00 + c11) + torch.sqrt(torch.clamp(0.25 * (c00 - c11) ** 2 + c01**2, min=0))
        radius = torch.ceil(3.0 * torch.sqrt(torch.clamp(lam, min=0)))
        visible = (z > near) & (det > 1e-12) & (u + radius > 0) & (u - radius < width) & (v + radius > 0) & (v - radius < height)
        visible &= opacity > ALPHA_MIN
        ex = torch.clamp(torch.ceil(3.0 * torch.sqrt(c00)), max=MAX_RADIUS)
        ey = torch.clamp(torch.ceil(3.0 * torch.sqrt(c11)), max=MAX_RADIUS)
        small = torch.maximum(ex, ey) <= SMALL_RADIUS
        big = torch.maximum(ex, ey)
        ex = torch.where(small, big, ex)
        ey = torch.where(small, big, ey)
        bx, by = torch.floor(u), torch.floor(v)
    idx = torch.nonzero(visible).flatten()
    dist = torch.linalg.norm(pc, dim=1).detach()  # the depth order's key: distance from the camera (rasterize_reference.SORT)
    idx = idx[torch.argsort(dist[idx], stable=True)]  # front to back
    py, px = torch.meshgrid(torch.arange(height, dtype=dt), torch.arange(width, dtype=dt), indexing="ij")
    px, py = px.reshape(-1, 1), py.reshape(-1, 1)  # [P, 1]
    dx = px + 0.5 - u[idx][None]
    dy = py + 0.5 - v[idx][None]
    a_, b_, c_ = c11[idx] / det[idx], -c01[idx] / det[idx], c00[idx] / det[idx]
    power = -0.5 * (a_ * dx * dx + 2 * b_ * dx * dy + c_ * dy * dy)
    alpha = torch.clamp(opacity[idx][None] * torch.exp(torch.clamp(power, max=0.0)), max=ALPHA_MAX)
    with torch.no_grad():
        inside = ((px >= bx[idx] - ex[idx]) & (px <= bx[idx] + ex[idx]) & (py >= by[idx] - ey[idx]) & (py <= by[idx] + ey[idx]))
        keep = inside & (alpha >= ALPHA_MIN) & (power <= 0)
    alpha = torch.where(keep, alpha, torch.zeros_like(alpha))
    trans = torch.cumprod(torch.cat([torch.ones_like(alpha[:, :1]), 1 - alpha[:, :-1]], 1), 1)
    weight = torch.where(trans.detach() >= T_MIN, trans * alpha, torch.zeros_like(alpha))
    rgb = weight @ torch.clamp(colors[idx], min=0.0)
    acc = weight.sum(1)
    rgb = rgb + (1 - acc)[:, None] * torch.as_tensor(background, dtype=dt)
    return rgb.reshape(height, width, 3), acc.reshape(height, width)
