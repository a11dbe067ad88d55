"""Perspective (tangent) views of an equirectangular image and back, in the SPEC's conventions.

A view is (yaw, pitch, fov) in degrees, as ``strata.backends.procedural.render.Camera``:
yaw 0 looks down -Z, positive yaw turns toward +X; pitch positive looks up; square images.
Sampling an ERP wraps horizontally (an image is continuous across u = 0) and clamps at the poles.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .erp import directions_to_erp, erp_pixel_directions


@dataclass(frozen=True)
class TangentView:
    yaw: float  # degrees
    pitch: float  # degrees
    fov: float  # degrees, horizontal = vertical (square view)


def cube_views(fov: float = 90.0) -> list[TangentView]:
    """The six cube faces (front, right, back, left, up, down); fov > 90 gives overlapping faces."""
    return [TangentView(0, 0, fov), TangentView(90, 0, fov), TangentView(180, 0, fov), TangentView(-90, 0, fov),
            TangentView(0, 90, fov), TangentView(0, -90, fov)]


def view_rotation(view: TangentView) -> np.ndarray:  # [3, 3] camera -> world; columns right, up, back
    yaw, pitch = np.radians(view.yaw), np.radians(view.pitch)
    forward = np.array([np.cos(pitch) * np.sin(yaw), np.sin(pitch), -np.cos(pitch) * np.cos(yaw)])
    right = np.array([np.cos(yaw), 0.0, np.sin(yaw)])
    up = np.cross(right, forward)
    return np.stack([right, up, -forward], axis=1)


def focal(view: TangentView, size: int) -> float:
    return 0.5 * size / np.tan(np.radians(view.fov) / 2.0)


def view_directions(view: TangentView, size: int) -> np.ndarray:  # [size, size, 3] unit world directions
    f = focal(view, size)
    c = (np.arange(size) + 0.5 - size / 2.0) / f
    x, y = np.meshgrid(c, -c)
    d_cam = np.stack([x, y, -np.ones_like(x)], axis=-1)
    d = d_cam @ view_rotation(view).T
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def wrap_pad(image: np.ndarray, pad: int) -> np.ndarray:
    """Pad columns by wrapping and rows by reflection across the pole (the pixel half a turn away): row -1-i
    is row i turned 180 degrees in longitude. (The turn is taken on the unpadded rows: turning the padded,
    wider rows put the pole rows 2 * pad columns off over half the width.) Reference:
    ``strata.pipeline.superres.pad_erp_reference``."""
    w = image.shape[1]
    turned = np.roll(image, w // 2, axis=1)
    rows = np.concatenate([turned[np.arange(pad - 1, -1, -1)], image, turned[np.arange(image.shape[0] - 1, image.shape[0] - 1 - pad, -1)]], axis=0)
    return np.concatenate([rows[:, w - pad:], rows, rows[:, :pad]], axis=1)


def sample_erp(erp: np.ndarray,  # [H, W] or [H, W, C]
               directions: np.ndarray,  # [..., 3]
               interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """ERP values in the given directions, bilinear (or nearest) with wrap-around and pole continuity."""
    h, w = erp.shape[:2]
    u, v = directions_to_erp(directions, w, h)
    pad = 2
    padded = wrap_pad(erp, pad)
    map_x = (u + pad).astype(np.float32)
    map_y = (v + pad).astype(np.float32)
    return cv2.remap(padded, map_x, map_y, interpolation, borderMode=cv2.BORDER_REPLICATE)


def erp_to_view(erp: np.ndarray, view: TangentView, size: int, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    return sample_erp(erp, view_directions(view, size), interpolation)


@dataclass
class ViewFootprint:
    """Where each ERP pixel lands in a view: pixel coordinates (x, y), and which ERP pixels it covers."""
    x: np.ndarray  # [H, W] float32 column in the view (pixel centres at +0.5)
    y: np.ndarray  # [H, W] float32 row
    inside: np.ndarray  # [H, W] bool: in front of the view and inside its square
    radius: np.ndarray  # [H, W] float32: distance from the view centre, 0 at the centre, 1 at the edge midpoints


def erp_footprint(view: TangentView, size: int, width: int, height: int) -> ViewFootprint:
    return direction_footprint(view, size, erp_pixel_directions(width, height))


def direction_footprint(view: TangentView, size: int, d: np.ndarray,  # [..., 2 or more dims, 3] unit world directions
                        ) -> ViewFootprint:
    """``erp_footprint`` for any grid of directions (e.g. [K, 1, 3]: only a hole's ERP pixels)."""
    cam = d @ view_rotation(view)  # world -> camera (rotation is orthonormal)
    z = -cam[..., 2]
    f = focal(view, size)
    safe = np.where(z > 1e-6, z, 1.0)
    px = cam[..., 0] / safe
    py = cam[..., 1] / safe
    x = px * f + size / 2.0
    y = -py * f + size / 2.0
    inside = (z > 1e-6) & (x >= 0) & (x < size) & (y >= 0) & (y < size)
    radius = np.maximum(np.abs(px), np.abs(py)) * f / (size / 2.0)
    return ViewFootprint(x.astype(np.float32), y.astype(np.float32), inside, radius.astype(np.float32))


def view_to_erp(image: np.ndarray,  # [size, size] or [size, size, C]
                footprint: ViewFootprint, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """Resample a view back onto the ERP grid (values outside the footprint are 0)."""
    out = cv2.remap(image, footprint.x - 0.5, footprint.y - 0.5, interpolation, borderMode=cv2.BORDER_REPLICATE)
    out[~footprint.inside] = 0
    return out


def blend_weight(footprint: ViewFootprint, feather: float = 0.25) -> np.ndarray:
    """1 in the view's middle falling smoothly to 0 at its edges (the last ``feather`` of its half-width)."""
    t = np.clip((1.0 - footprint.radius) / feather, 0.0, 1.0)
    w = t * t * (3.0 - 2.0 * t)
    return np.where(footprint.inside, w, 0.0).astype(np.float32)
