"""Inpainting that respects the panorama: wrap-padded across the seam, tangent views near the poles.

The ERP is padded with its own opposite columns, so a hole at u = 0 is filled from both sides;
pixels of a hole above ``pole_latitude`` (or below its negative) are filled again in the up / down
cube face, where the ERP's stretching is gone, and blended into the ERP result over a latitude
band. Methods: a membrane (harmonic) fill from the hole's rim (``membrane``: smooth, follows the
lighting gradient of the surface, no texture), OpenCV xphoto's frequency-selective reconstruction
(``fsr``: texture, but blocky in large holes) or Telea.
"""

from __future__ import annotations

import cv2
import numpy as np

from .erp import erp_latitudes
from .fill import laplace_fill
from .tangent import TangentView, blend_weight, erp_footprint, erp_to_view, view_to_erp

METHODS = ("membrane", "fsr", "telea")


def _inpaint_plain(image: np.ndarray, mask: np.ndarray, method: str, radius: int,
                   source: np.ndarray | None = None) -> np.ndarray:
    """Fill ``mask`` from the pixels in ``source`` (default: everything outside the mask)."""
    if not mask.any():
        return image.copy()
    blocked = mask if source is None else (mask | ~source)
    if blocked.all():
        blocked = mask
    if method == "telea":
        return cv2.inpaint(image, blocked.astype(np.uint8) * 255, radius, cv2.INPAINT_TELEA)
    # membrane / FSR cost grows with the image: work on the hole's bounding box plus a margin
    ys, xs = np.nonzero(mask)
    margin = max(16, (ys.max() - ys.min() + xs.max() - xs.min()) // 4)
    y0, y1 = max(0, ys.min() - margin), min(mask.shape[0], ys.max() + margin + 1)
    x0, x1 = max(0, xs.min() - margin), min(mask.shape[1], xs.max() + margin + 1)
    crop = np.ascontiguousarray(image[y0:y1, x0:x1])
    valid = np.where(blocked[y0:y1, x0:x1], 0, 255).astype(np.uint8)
    out = image.copy()
    if not valid.any():
        return out
    if method == "membrane":
        filled = _membrane(crop, mask[y0:y1, x0:x1], valid == 0)
    else:
        filled = crop.copy()
        cv2.xphoto.inpaint(crop, valid, filled, cv2.xphoto.INPAINT_FSR_FAST)
    out[y0:y1, x0:x1] = np.where(mask[y0:y1, x0:x1, None], filled, crop)
    return out


def _membrane(crop: np.ndarray, hole: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """Harmonic fill of ``hole`` from the unblocked pixels; pixels blocked but not in the hole are a
    barrier. A membrane is smooth, so a large hole is solved on a grid coarse enough for a direct
    solve (at most MAX_DIRECT unknowns) and upsampled."""
    from .fill import MAX_DIRECT

    barrier = blocked & ~hole
    factor = int(np.ceil(np.sqrt(hole.sum() / MAX_DIRECT)))
    if factor <= 1:
        out = laplace_fill(crop.astype(np.float64), hole, wrap=False, ignore=barrier if barrier.any() else None)
        return np.clip(out + 0.5, 0, 255).astype(np.uint8)
    h, w = hole.shape
    hs, ws = -(-h // factor), -(-w // factor)
    pad = ((0, hs * factor - h), (0, ws * factor - w))
    known = np.pad(~blocked, pad)
    img = np.pad(crop.astype(np.float64), pad + ((0, 0),))
    k4 = known.reshape(hs, factor, ws, factor)
    counts = k4.sum(axis=(1, 3))
    sums = (img * known[..., None]).reshape(hs, factor, ws, factor, 3).sum(axis=(1, 3))
    small = sums / np.maximum(counts, 1)[..., None]
    small_hole = (counts == 0) & np.pad(hole, pad).reshape(hs, factor, ws, factor).any(axis=(1, 3))
    small_barrier = (counts == 0) & ~small_hole
    if small_hole.all():
        return crop.copy()
    solved = laplace_fill(small, small_hole, wrap=False, ignore=small_barrier if small_barrier.any() else None)
    up = cv2.resize(solved.astype(np.float32), (ws * factor, hs * factor), interpolation=cv2.INTER_LINEAR)[:h, :w]
    return np.where(hole[..., None], np.clip(up + 0.5, 0, 255), crop).astype(np.uint8)


def _seam_shift(mask: np.ndarray) -> int:
    """A column shift that puts the widest run of hole-free columns at the seam (circularly)."""
    cols = mask.any(axis=0)
    if cols.all() or not cols.any():
        return 0
    w = len(cols)
    doubled = np.concatenate([cols, cols])
    best_len, best_start, run, start = 0, 0, 0, 0
    for i, c in enumerate(doubled):
        if c:
            run = 0
            continue
        if run == 0:
            start = i
        run += 1
        if run > best_len:
            best_len, best_start = run, start
    centre = (best_start + best_len // 2) % w
    return -centre


def _fill_erp(rgb: np.ndarray, mask: np.ndarray, method: str, pad: int, radius: int, source: np.ndarray | None) -> np.ndarray:
    w = mask.shape[1]
    shift = _seam_shift(mask)
    img, m = np.roll(rgb, shift, axis=1), np.roll(mask, shift, axis=1)
    src = None if source is None else np.roll(source, shift, axis=1)

    def wrap(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate([a[:, w - pad:], a, a[:, :pad]], axis=1))
    out = _inpaint_plain(wrap(img), wrap(m), method, radius, None if src is None else wrap(src))[:, pad:pad + w]
    return np.roll(out, -shift, axis=1)


def inpaint_erp(rgb: np.ndarray,  # [H, W, 3] uint8
                mask: np.ndarray,  # [H, W] bool, True = fill
                method: str = "fsr", pad_fraction: float = 0.125, pole_latitude: float = 60.0,
                radius: int = 5, surfaces: np.ndarray | None = None) -> np.ndarray:
    """``surfaces`` ([H, W] ints, e.g. floor / each wall / ceiling): a hole pixel is filled only from
    pixels of its own surface, so a removed sofa is replaced by floor below and wall above."""
    if method not in METHODS:
        raise ValueError(f"complete.method: unknown '{method}' (available: {', '.join(METHODS)})")
    h, w = mask.shape
    if not mask.any():
        return rgb.copy()
    pad = min(max(4, int(pad_fraction * w)), w)
    groups = [None] if surfaces is None else [int(k) for k in np.unique(surfaces[mask])]
    out = rgb.copy()
    for k in groups:
        hole = mask if k is None else mask & (surfaces == k)
        source = None if k is None else (surfaces == k) & ~mask
        if source is not None and source.sum() < 16:
            source = None  # the whole surface is hidden: fill from whatever borders it
        filled = _fill_erp(rgb, hole, method, pad, radius, source)
        out = np.where(hole[..., None], filled, out)
    lat = np.degrees(erp_latitudes(h))
    band = 10.0
    for sign in (1.0, -1.0):
        polar = mask & (sign * lat[:, None] > pole_latitude - band)
        if not polar.any():
            continue
        fov = 2.0 * (90.0 - (pole_latitude - band)) + 10.0
        size = max(32, w // 4)
        view = TangentView(0.0, 90.0 * sign, min(fov, 150.0))
        face_mask = erp_to_view(mask.astype(np.uint8), view, size, cv2.INTER_NEAREST).astype(bool)
        original = erp_to_view(rgb, view, size)
        face_in = np.where(face_mask[..., None], 0, original).astype(np.uint8)
        face_source = None
        if surfaces is not None:  # near a pole one surface dominates (floor, ceiling, ground, sky)
            face_surf = erp_to_view(surfaces, view, size, cv2.INTER_NEAREST)
            main = np.bincount(face_surf[face_mask].astype(np.int64)).argmax() if face_mask.any() else 0
            face_source = (face_surf == main) & ~face_mask
        filled = _inpaint_plain(face_in, face_mask, method, radius, face_source)
        fp = erp_footprint(view, size, w, h)
        back = view_to_erp(filled, fp)
        t = np.clip((sign * lat - (pole_latitude - band)) / band, 0.0, 1.0)[:, None] * (blend_weight(fp, 0.1) > 0)
        mix = (t[..., None] * back + (1 - t[..., None]) * out).astype(np.uint8)
        out = np.where(polar[..., None], mix, out)
    return out


def extend_to_shadows(rgb: np.ndarray, hole: np.ndarray, surfaces: np.ndarray | None, band: int,
                      darkness: float = 0.8) -> np.ndarray:
    """The hole plus the shadow its asset casts: pixels within ``band`` of the hole, connected to
    it, darker than ``darkness`` x the median brightness of their surface just outside the band.
    (The object's shadow goes with it; composition re-bakes contact shadows where it stands.)"""
    if band <= 0 or not hole.any():
        return hole
    h, w = hole.shape
    lum = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32)
    pad = min(w, 2 * band + 1)
    wrapped = np.concatenate([hole[:, w - pad:], hole, hole[:, :pad]], axis=1)
    dist = cv2.distanceTransform(np.where(wrapped, 0, 255).astype(np.uint8), cv2.DIST_L2, 5)
    near_p = (dist > 0) & (dist <= band)
    near = near_p[:, pad:pad + w]
    ring = ((dist > band) & (dist <= 2 * band))[:, pad:pad + w]
    surf = np.zeros((h, w), np.int64) if surfaces is None else surfaces.astype(np.int64)
    dark = np.zeros((h, w), bool)
    for k in np.unique(surf[near]):
        ref = lum[ring & (surf == k)]
        if len(ref) < 16:
            continue
        dark |= near & (surf == k) & (lum < darkness * float(np.median(ref)))
    # keep the dark pixels connected to the hole (across the seam too)
    both = np.concatenate([(dark | hole)[:, w - pad:], dark | hole, (dark | hole)[:, :pad]], axis=1)
    count, comp = cv2.connectedComponents(both.astype(np.uint8), connectivity=8)
    touching = np.zeros(count, bool)
    touching[np.unique(comp[wrapped])] = True
    touching[0] = False
    grown = touching[comp][:, pad:pad + w]
    return grown | hole


def mean_fill(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Baseline: the hole gets the mean colour of the pixels bordering it."""
    ring = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool) & ~mask
    colour = rgb[ring].mean(axis=0) if ring.any() else rgb[~mask].mean(axis=0) if (~mask).any() else np.full(3, 127.0)
    out = rgb.copy()
    out[mask] = np.round(colour).astype(np.uint8)
    return out


def telea_plain(rgb: np.ndarray, mask: np.ndarray, radius: int = 5) -> np.ndarray:
    """Baseline: OpenCV Telea on the ERP as a flat image (no wrap, no pole handling)."""
    return _inpaint_plain(rgb, mask, "telea", radius)


def inpaint_view(rgb: np.ndarray, mask: np.ndarray, method: str = "membrane", radius: int = 5) -> np.ndarray:
    """Fill ``mask`` in a flat (pinhole) view -- no seam, no poles -- by ``method`` (one of METHODS)."""
    if method not in METHODS:
        raise ValueError(f"inpaint.method: unknown '{method}' (available: {', '.join(METHODS)})")
    return _inpaint_plain(rgb, mask, method, radius)
