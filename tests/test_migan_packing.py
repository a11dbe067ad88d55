"""Hole views packed several to a network call (``OnnxInpaintConfig.density``) against the reference (one
full-size view a hole): the packing itself (each view comes back filled as if alone, in its place), the
back-projection of only a hole's pixels, and the real MI-GAN's fills and calls on both paths."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from strata.backends.onnx.inpaint import PACK_GAP, pack_views, view_samples, view_size
from strata.backends.onnx.migan import MiganInpaintConfig, MiganInpaintModel, migan_model_path
from strata.ops.erp import erp_pixel_directions
from strata.ops.tangent import TangentView, erp_footprint, view_to_erp


def telea(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """A local filler (each pixel from a 3 px neighbourhood): a packed view must come back as if filled alone."""
    return cv2.inpaint(image, mask.astype(np.uint8) * 255, 3, cv2.INPAINT_TELEA)


def textured(size: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    image = cv2.GaussianBlur(rng.integers(0, 256, (size, size, 3)).astype(np.uint8), (5, 5), 0)
    mask = np.zeros((size, size), bool)
    c = size // 2
    r = max(3, size // 6)
    mask[c - r:c + r, c - r // 2:c + r] = True
    return image, mask


def test_packed_views_come_back_filled_as_if_alone_and_in_place():
    sizes = [512, 200, 180, 180, 150, 120, 64, 40]
    views = [textured(s, i) for i, s in enumerate(sizes)]
    calls = []

    def counted(image, mask):
        calls.append(image.shape)
        return telea(image, mask)
    packed = pack_views(counted, [v[0] for v in views], [v[1] for v in views], 512)
    assert len(calls) < len(sizes)  # several views share a call
    assert calls.count((512, 512, 3)) == len(calls)  # every call is one canvas of the network's size
    for (image, mask), out in zip(views, packed):
        s = image.shape[0]
        if s == 512:  # as large as the canvas: filled alone, exactly one call on it
            np.testing.assert_array_equal(out, telea(image, mask))
            continue
        border = cv2.copyMakeBorder(image, PACK_GAP, PACK_GAP, PACK_GAP, PACK_GAP, cv2.BORDER_REFLECT)
        border_mask = cv2.copyMakeBorder(mask.astype(np.uint8), PACK_GAP, PACK_GAP, PACK_GAP, PACK_GAP, cv2.BORDER_REFLECT).astype(bool)
        alone = telea(border, border_mask)[PACK_GAP:PACK_GAP + s, PACK_GAP:PACK_GAP + s]
        np.testing.assert_array_equal(out, np.where(mask[..., None], alone, image))
        np.testing.assert_array_equal(out[~mask], image[~mask])


def test_view_size_follows_the_panorama_resolution():
    small, wide = TangentView(10, -20, 30.0), TangentView(0, 0, 100.0)
    assert view_size(small, 1024, 512, 0.0) == 512  # the reference: every hole a full-size view
    s = view_size(small, 1024, 512, 2.0)
    assert s == int(np.ceil(2 * np.tan(np.radians(15)) * 2 * 1024 / (2 * np.pi)))  # 2 view px per ERP px at its centre
    assert view_size(small, 2048, 512, 2.0) > s
    assert view_size(wide, 1024, 512, 2.0) == 512  # no room beside it: alone, as the reference


@pytest.mark.parametrize("w, rows, cols", [(256, (20, 60), (130, 190)), (1024, (40, 300), (300, 520))])  # the second: 57,200 pixels
def test_view_samples_are_view_to_erp_at_the_holes_pixels(w, rows, cols):
    h = w // 2
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (96, 96, 3)).astype(np.uint8)
    view = TangentView(40 if w == 256 else 20, 25 if w == 256 else 0, 50.0 if w == 256 else 110.0)
    hole = np.zeros((h, w), bool)
    hole[rows[0]:rows[1], cols[0]:cols[1]] = True
    full = view_to_erp(image, erp_footprint(view, 96, w, h))
    fp_inside = erp_footprint(view, 96, w, h).inside
    values, inside = view_samples(image, view, erp_pixel_directions(w, h)[hole])
    assert values.shape == (int(hole.sum()), 3) and inside.any()
    np.testing.assert_array_equal(inside, fp_inside[hole])
    np.testing.assert_array_equal(values[inside], full[hole][inside])


@pytest.mark.skipif(not migan_model_path().is_file(), reason=f"MI-GAN not installed at {migan_model_path()} (run make setup)")
def test_migan_packed_fills_match_the_reference_in_fewer_calls():
    w, h = 512, 256
    d = erp_pixel_directions(w, h)
    rgb = np.clip((0.5 + 0.4 * d) * 255 + 0.5, 0, 255).astype(np.uint8)  # a smooth field: any good fill stays near it
    mask = np.zeros((h, w), bool)
    for row, col, r in ((100, 60, 7), (115, 220, 5), (90, 400, 8)):
        mask[row - r:row + r, col - r:col + r] = True
    model = MiganInpaintModel(MiganInpaintConfig())
    calls = []
    fill = model.fill_view
    model.fill_view = lambda image, m: (calls.append(image.shape), fill(image, m))[1]
    ref, ref_done, ref_records = model.inpaint_holes(rgb, mask, density=0.0)
    ref_calls, calls[:] = len(calls), []
    out, done, records = model.inpaint_holes(rgb, mask, density=2.0)
    assert ref_calls == 3 and len(calls) == 1  # three holes: three calls for the reference, one canvas packed
    np.testing.assert_array_equal(done, ref_done)
    assert [r["pixels"] for r in records] == [r["pixels"] for r in ref_records]
    assert all(r["view"]["size"] < 512 for r in records) and all(r["view"]["size"] == 512 for r in ref_records)
    np.testing.assert_array_equal(out[~mask], rgb[~mask])
    err = np.abs(out[mask].astype(float) - rgb[mask]).mean()
    ref_err = np.abs(ref[mask].astype(float) - rgb[mask]).mean()
    assert err < max(1.5 * ref_err, ref_err + 2.0), (err, ref_err)  # as close to the field as the reference's
    assert np.abs(out[mask].astype(float) - ref[mask]).mean() < 6.0
