"""Area-weighted ERP sampling (strata.ops.erp_area): the summed-area fast path against the pixel-by-pixel
reference, bilinear where a footprint is a pixel, and what it is for -- no aliased grain at the poles."""

import numpy as np
import pytest

from strata.eval.capture import CaptureConfig, capture_views, reference_views
from strata.ops import erp_area as ea
from strata.ops.erp import directions_to_erp, erp_pixel_directions
from strata.ops.tangent import TangentView, erp_to_view, sample_erp, view_directions


def test_fast_path_matches_the_pixel_by_pixel_reference():
    rng = np.random.default_rng(3)
    erp = rng.uniform(0, 255, (24, 48, 3)).astype(np.float32)
    d = rng.normal(size=(150, 3))
    d[:20] = [0.01, -1, 0.02]  # footprints holding the nadir ...
    d[20:40, 1] = 40.0  # ... and the zenith
    radius = rng.uniform(0.0, 0.4, 150)
    u, v, du, dv = ea.footprint_box(d, radius, 48, 24)
    wide = (du > 1) | (dv > 1)
    assert wide.sum() > 100 and (du == 48).sum() >= 20  # most integrated, the polar ones the whole row
    fast = ea.sample_erp_area(erp, d, radius)
    slow = ea.sample_erp_area_reference(erp, d, radius)
    np.testing.assert_allclose(fast[wide], slow[wide], atol=2e-3)
    np.testing.assert_array_equal(fast[~wide], sample_erp(erp, d[~wide]).reshape(-1, 3))


def test_a_one_pixel_box_is_bilinear():
    rng = np.random.default_rng(4)
    erp = rng.uniform(0, 255, (32, 64, 3)).astype(np.float32)
    d = rng.normal(size=(400, 3))
    u, v = directions_to_erp(d, 64, 32)
    inner = (v > 0) & (v < 31)  # the bilinear sample reflects across the pole; the box stops at it
    ones = np.ones(int(inner.sum()))
    box = ea._box_mean(ea.summed_area(erp), u[inner], v[inner], ones, ones)
    np.testing.assert_allclose(box, sample_erp(erp, d[inner]).reshape(-1, 3), atol=1e-3)


def test_views_of_a_smooth_panorama_agree_with_the_point_samples_and_constants_stay_constant():
    w, h = 256, 128
    d = erp_pixel_directions(w, h)
    smooth = (128 + 100 * d[..., [0, 1, 2]]).astype(np.float32)  # a linear function of the direction
    const = np.full((h, w, 3), 77.0, np.float32)
    for view in capture_views():  # poles and seam included
        area = ea.erp_to_view_area(smooth, view, 64)
        point = erp_to_view(smooth, view, 64)
        assert np.abs(area - point).max() < 2.5, view
        np.testing.assert_allclose(ea.erp_to_view_area(const, view, 64), 77.0, atol=1e-3)


def test_the_nadir_of_fine_stripes_is_their_mean_not_an_aliased_grain():
    w, h = 1024, 512
    stripes = np.zeros((h, w, 3), np.float32)
    stripes[:, ::2] = 255  # one-column stripes: what a view pixel spans near the pole averages them
    nadir = TangentView(0, -90, 90)
    area = ea.erp_to_view_area(stripes, nadir, 256)[96:160, 96:160]
    point = erp_to_view(stripes, nadir, 256)[96:160, 96:160]
    assert abs(area.mean() - 127.5) < 2 and area.std() < 15
    assert point.std() > 50  # the bilinear sample lands on one stripe or the other
    horizon = TangentView(0, 0, 90)  # at the horizon a view pixel spans ~1-1.3 columns: the stripes stay
    assert ea.erp_to_view_area(stripes, horizon, 256)[120:136, :].std() > 50


def test_pixel_radius_matches_the_spacing_of_neighbouring_rays():
    view = TangentView(30, -20, 90)
    d = view_directions(view, 64)
    across, down = d[:-1, 1:] - d[:-1, :-1], d[1:, :-1] - d[:-1, :-1]
    side = np.sqrt(np.linalg.norm(np.cross(across, down), axis=-1))  # the square root of a pixel's solid angle
    r = ea.view_pixel_radius(view, 64)[:-1, :-1]
    np.testing.assert_allclose(2 * r, side, rtol=0.02)


def test_bad_reference_names_the_field():
    with pytest.raises(ValueError, match="capture.reference"):
        CaptureConfig(reference="nearest").validate()
    with pytest.raises(ValueError, match="reference"):
        reference_views(np.zeros((8, 16, 3), np.uint8), capture_views()[:1], 8, "nearest")
