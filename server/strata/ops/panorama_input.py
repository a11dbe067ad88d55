"""Uploaded panoramas as they come: nearly 2:1 is made 2:1, pixels that carry no image are found and filled.

Cameras and stitchers hand over panoramas a few pixels off 2:1 (1181 x 591), with the zenith or
nadir they never scanned left black, or with a flat disc (a tripod cover, a logo) pasted over the
nadir. ``normalise_panorama`` resamples the first to exactly 2:1, finds the other two and fills
them with the project's panorama inpainting (``ops.inpaint.inpaint_erp``, membrane: harmonic from
the rim, across the seam, the poles in their cube face), and says in plain lines what it did.
What cannot be a panorama (further than ``aspect_tolerance`` from 2:1) is a ``PanoramaInputError``
naming the field "image". Pure numerics: no file is read or written here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .inpaint import inpaint_erp


class PanoramaInputError(ValueError):
    """The image cannot be taken as an equirectangular panorama; ``field`` is the input that is wrong."""

    def __init__(self, message: str, field: str = "image") -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class InputConfig:
    aspect_tolerance: float = 0.02  # width / height within 2 x (1 +- this) is resampled to exactly 2:1 (0.02: 1.96..2.04); further off is refused
    black_level: int = 8  # a pixel is near black when its largest channel is at most this (0..255)
    cap_share: float = 0.97  # a row from the top (bottom) belongs to an unscanned cap when at least this share of its pixels is near black
    star_share: float = 0.003  # a black run with at least this share of pixels brighter than 4 x black_level is a night sky (stars), not a cap
    max_cap_degrees: float = 45.0  # a black run reaching further than this from its pole is a dark picture, left as it is
    rim_rows: int = 2  # rows beyond a cap whose near-black pixels, touching it from the pole side, join it (a ragged stitch edge)
    patch_std: float = 3.0  # per-channel standard deviation (0..255) of a nadir patch's pixels, at most
    patch_tolerance: float = 12.0  # largest |channel - the patch colour| of a pixel that belongs to the patch (0..255)
    patch_share: float = 0.6  # share of a row's pixels a nadir patch covers, at least, in the bottom row and ...
    min_patch_rows: int = 3  # ... in at least this many rows from the nadir
    min_patch_degrees: float = 2.0  # degrees from the nadir a patch reaches, at least: within a row or two of a pole every photo is nearly one colour
    max_patch_degrees: float = 30.0  # a flat patch reaching further than this from the nadir is the scene (a plain floor), not a patch
    patch_margin: int = 1  # pixels around a found patch that go with it (its edge's blend with the scene)
    edge_contrast: float = 24.0  # median largest |channel - patch colour| of the pixels 1-3 px outside a patch, at least: a pasted disc ends at an edge, a plain floor fades out

    def validate(self) -> None:
        if not 0.0 <= self.aspect_tolerance <= 0.25:
            raise ValueError(f"input.aspect_tolerance: {self.aspect_tolerance} must be within 0..0.25")
        if not 0 <= self.black_level <= 63:
            raise ValueError(f"input.black_level: {self.black_level} must be within 0..63 (4 x it is the star level)")
        for name in ("cap_share", "star_share", "patch_share"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"input.{name}: {getattr(self, name)} must be within (0, 1]")
        for name in ("max_cap_degrees", "min_patch_degrees", "max_patch_degrees"):
            if not 0.0 <= getattr(self, name) <= 90.0:
                raise ValueError(f"input.{name}: {getattr(self, name)} must be within 0..90 degrees")
        if self.min_patch_degrees > self.max_patch_degrees:
            raise ValueError(f"input.min_patch_degrees: {self.min_patch_degrees} must be at most max_patch_degrees ({self.max_patch_degrees})")
        for name in ("rim_rows", "min_patch_rows", "patch_margin"):
            if getattr(self, name) < 0:
                raise ValueError(f"input.{name}: {getattr(self, name)} must be >= 0")
        for name in ("patch_std", "patch_tolerance", "edge_contrast"):
            if not 0.0 <= getattr(self, name) <= 255.0:
                raise ValueError(f"input.{name}: {getattr(self, name)} must be within 0..255")


def panorama_size(width: int, height: int, config: InputConfig = InputConfig()) -> tuple[int, int]:
    """(width, height) the panorama will have once normalised, from its size alone (so a caller can
    refuse before decoding); a ``PanoramaInputError`` when it is too far from 2:1."""
    lo, hi = 2.0 * (1.0 - config.aspect_tolerance), 2.0 * (1.0 + config.aspect_tolerance)
    if width < 1 or height < 1 or not lo <= width / height <= hi:
        aspect = f"{width / height:.3f}" if height >= 1 else "undefined"
        raise PanoramaInputError(f"an equirectangular panorama is 2:1 (width / height {lo:.2f}..{hi:.2f} is resampled to it); "
                                 f"this one is {width}x{height} (aspect {aspect})")
    return 2 * height, height


def normalise_panorama(rgb: np.ndarray,  # [H, W, 3] uint8, sRGB
                       config: InputConfig = InputConfig(),
                       ) -> tuple[np.ndarray, np.ndarray, list[str]]:  # [H, 2H, 3] uint8, [H, 2H] bool unknown (now filled), notes
    """The panorama made exactly 2:1 (height kept), its unscanned caps and nadir patch filled; the
    mask of the pixels that carried no image; one human-readable line per thing done or left."""
    config.validate()
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise PanoramaInputError(f"expected an [H, W, 3] uint8 RGB image; got shape {tuple(rgb.shape)} {rgb.dtype}")
    h, w = rgb.shape[:2]
    width, height = panorama_size(w, h, config)
    notes: list[str] = []
    if width != w:
        # cv2.resize replicates the border instead of wrapping the seam: at most 4 % of a pixel's worth there
        interpolation = cv2.INTER_AREA if width < w else cv2.INTER_CUBIC
        rgb = cv2.resize(np.ascontiguousarray(rgb), (width, height), interpolation=interpolation)
        notes.append(f"resampled {w}x{h} to {width}x{height} (aspect {w / h:.3f} -> 2:1)")
    unknown = np.zeros((height, width), bool)
    for from_top, pole in ((True, "zenith"), (False, "nadir")):
        rows, note = unscanned_cap(rgb, from_top, config)
        if note:
            notes.append(note)
        if rows:
            band = _band(rgb, rows + config.rim_rows, from_top)
            _set_band(unknown, _with_rim(_brightest(band) <= config.black_level, rows), from_top)
            notes.append(f"rows {_row_span(rows, height, from_top)} at the {pole} are unscanned (black): filled")
    if not unknown[-1].any():  # a black nadir is the cap; otherwise look for a flat patch over it
        patch, colour = nadir_patch(rgb, config)
        if patch.any():
            unknown |= patch
            top = int(np.argmax(patch.any(axis=1)))
            rgb_text = ",".join(str(int(c)) for c in colour)
            notes.append(f"rows {top}-{height - 1} at the nadir hold a flat patch (rgb {rgb_text}: a tripod or logo) "
                         f"reaching {180.0 * (height - top) / height:.0f} degrees from it: filled")
    if unknown.any():
        rgb = fill_unknown(rgb, unknown)
    return rgb, unknown, notes


def unscanned_cap(rgb: np.ndarray,  # [H, W, 3] uint8
                  from_top: bool, config: InputConfig = InputConfig(),
                  ) -> tuple[int, str | None]:  # rows of the cap counted from its pole (0: none), a note when a dark run was left
    """The run of rows from the zenith (``from_top``) or the nadir that are near black nearly
    everywhere, when it is uniformly black (no stars) and stays within ``max_cap_degrees``."""
    h = rgb.shape[0]
    limit = int(config.max_cap_degrees / 180.0 * h)
    brightest = _brightest(_band(rgb, limit + 1, from_top))  # [<= limit + 1, W], row 0 at the pole
    black_rows = (brightest <= config.black_level).mean(axis=1) >= config.cap_share
    run = len(black_rows) if black_rows.all() else int(np.argmin(black_rows))
    if run == 0:
        return 0, None
    pole = "zenith" if from_top else "nadir"
    if run > limit:
        beyond = (_brightest(_band(rgb, h, from_top)) <= config.black_level).mean(axis=1) >= config.cap_share
        run = h if beyond.all() else int(np.argmin(beyond))
        return 0, (f"rows {_row_span(run, h, from_top)} at the {pole} are near black but reach "
                   f"{180.0 * run / h:.0f} degrees from it: taken as a dark scene, kept")
    stars = int((brightest[:run] > 4 * config.black_level).sum())
    if stars >= config.star_share * run * rgb.shape[1]:
        return 0, f"rows {_row_span(run, h, from_top)} at the {pole} are dark with {stars} bright points (a night sky): kept"
    return run, None


def nadir_patch(rgb: np.ndarray,  # [H, W, 3] uint8
                config: InputConfig = InputConfig(),
                ) -> tuple[np.ndarray, np.ndarray]:  # [H, W] bool the patch (none: all False), [3] its colour
    """A flat patch over the nadir: the pixels within ``patch_tolerance`` of the bottom row's median
    colour, connected to the bottom row, with what they enclose (a logo's lettering). It counts when
    it covers at least ``patch_share`` of each row out to ``min_patch_rows`` and ``min_patch_degrees``,
    its pixels spread by at most ``patch_std``, it stays within ``max_patch_degrees`` of the nadir,
    and it ends at an edge: the pixels 1-3 px outside it differ from its colour by ``edge_contrast``
    (median). A plain floor fades out past the tolerance instead; a pasted disc stops."""
    h, w = rgb.shape[:2]
    colour = np.median(rgb[-1].reshape(-1, 3), axis=0)
    none = np.zeros((h, w), bool)
    limit = int(config.max_patch_degrees / 180.0 * h)
    band = rgb[h - limit - 1:] if limit + 1 < h else rgb  # a patch reaching the band's first row is the scene
    near = _near(band, colour, config.patch_tolerance)
    if near[-1].mean() < config.patch_share:
        return none, colour
    count, labels = cv2.connectedComponents(near.astype(np.uint8), connectivity=8)
    touching = np.zeros(count, bool)
    touching[labels[-1][near[-1]]] = True
    patch = touching[labels]
    if patch[0].any() and limit + 1 < h:
        return none, colour
    least = max(1, config.min_patch_rows, math.ceil(config.min_patch_degrees / 180.0 * h))
    covered = patch[::-1].mean(axis=1) >= config.patch_share
    if (len(covered) if covered.all() else int(np.argmin(covered))) < least:
        return none, colour
    if band[patch].std(axis=0).max() > config.patch_std:
        return none, colour
    # what the patch encloses (lettering, a logo's inner ring) is part of it; the seam is no edge
    count, labels = cv2.connectedComponents((~patch).astype(np.uint8), connectivity=4)
    open_ = np.zeros(count, bool)
    open_[labels[0][~patch[0]]] = True
    patch |= ~open_[labels]
    ring = cv2.dilate(patch.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool) & \
        ~cv2.dilate(patch.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    if not ring.any():
        return none, colour
    contrast = np.abs(band[ring].astype(np.int16) - colour.astype(np.int16)).max(axis=-1)
    if float(np.median(contrast)) < config.edge_contrast:
        return none, colour
    if config.patch_margin:  # the blend at a pasted edge (anti-aliasing, JPEG) goes with the patch
        k = 2 * config.patch_margin + 1
        patch = cv2.dilate(patch.astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)
    out = none
    out[h - len(band):] = patch
    return out, colour


def fill_unknown(rgb: np.ndarray,  # [H, W, 3] uint8
                 unknown: np.ndarray,  # [H, W] bool, True = carries no image
                 max_width: int = 1024,  # the fill is solved at most this wide and upsampled
                 ) -> np.ndarray:  # [H, W, 3] uint8, the known pixels as they were
    """The unknown pixels filled by ``inpaint_erp``'s membrane (harmonic from the rim, across the
    seam, the poles in their cube face). A membrane carries no detail, so a wider panorama is
    filled at ``max_width`` (each small pixel the mean of its known pixels) and the unknown pixels
    take the upsampled result: an 8192-wide cap in a few seconds instead of most of a minute."""
    h, w = unknown.shape
    if w > max_width:
        size = (max_width, max(1, round(h * max_width / w)))
        known = cv2.resize((~unknown).astype(np.float32), size, interpolation=cv2.INTER_AREA)
        sums = cv2.resize(np.where(unknown[..., None], 0, rgb).astype(np.float32), size, interpolation=cv2.INTER_AREA)
        small = np.clip(sums / np.maximum(known, 1e-6)[..., None] + 0.5, 0, 255).astype(np.uint8)
        up = cv2.resize(_membrane_fill(small, known < 0.5), (w, h), interpolation=cv2.INTER_LINEAR)
    else:
        up = _membrane_fill(rgb, unknown)
    out = rgb.copy()
    out[unknown] = up[unknown]
    return out


def _membrane_fill(rgb: np.ndarray, unknown: np.ndarray) -> np.ndarray:  # [H, W, 3] uint8, [H, W] bool
    """``inpaint_erp`` (membrane) after giving each unknown pixel its nearest known pixel's colour:
    the polar pass samples the panorama bilinearly, so what lies under the mask at its rim leaks
    into the fill, and a black cap left black would darken the whole pole."""
    if not unknown.any():
        return rgb
    _, label = cv2.distanceTransformWithLabels(unknown.astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    colour_of = np.zeros((int(label.max()) + 1, 3), np.uint8)
    colour_of[label[~unknown]] = rgb[~unknown]
    start = rgb.copy()
    start[unknown] = colour_of[label[unknown]]
    return inpaint_erp(start, unknown, method="membrane")


def _brightest(rgb: np.ndarray) -> np.ndarray:  # [..., 3] uint8 -> [...] uint8, the largest channel
    return np.maximum(np.maximum(rgb[..., 0], rgb[..., 1]), rgb[..., 2])


def _band(rgb: np.ndarray, rows: int, from_top: bool) -> np.ndarray:
    """The ``rows`` rows nearest the zenith (``from_top``) or the nadir, the pole's row first."""
    return rgb[:rows] if from_top else rgb[::-1][:rows]


def _set_band(mask: np.ndarray, band: np.ndarray, from_top: bool) -> None:
    """OR ``band`` (from ``_band``'s order) into ``mask`` in place."""
    if from_top:
        mask[:len(band)] |= band
    else:
        mask[::-1][:len(band)] |= band


def _near(rgb: np.ndarray, colour: np.ndarray, tolerance: float) -> np.ndarray:  # [..., 3] uint8 -> [...] bool
    return np.abs(rgb.astype(np.int16) - colour.astype(np.int16)).max(axis=-1) <= tolerance


def _with_rim(belongs: np.ndarray,  # [N, W] bool, row 0 at the pole: pixels that look like the cap
              rows: int) -> np.ndarray:  # [N, W] bool
    """The ``rows`` nearest the pole, plus, row by row beyond them to the band's end, pixels that
    ``belong`` and touch the cap from the pole side (the ragged edge of a stitched cap)."""
    mask = np.zeros_like(belongs)
    mask[:rows] = True
    for k in range(rows, len(belongs)):
        mask[k] = belongs[k] & mask[k - 1]
    return mask


def _row_span(rows: int, h: int, from_top: bool) -> str:
    return f"0-{rows - 1}" if from_top else f"{h - rows}-{h - 1}"
