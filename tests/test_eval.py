"""The reference rasteriser and the accuracy harness (with the one-Gaussian-per-pixel baseline)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from strata.eval import EvalConfig, evaluate_folder
from strata.ops.rasterize_reference import LOW_PASS, rasterize
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, write_panorama

IDENTITY = np.eye(3)


def gaussians(pos, sigma, color, alpha):
    n = len(pos)
    return (np.array(pos, float), np.full((n, 3), sigma, float) if np.isscalar(sigma) else np.array(sigma, float),
            np.tile([0, 0, 0, 1.0], (n, 1)), np.array(color, float), np.array(alpha, float))


def test_isotropic_footprint_is_the_analytic_2d_gaussian() -> None:
    size, fov, z, sigma, opacity = 65, 60.0, 5.0, 0.05, 0.8
    pos, scl, rot, col, alp = gaussians([[0.0, 0.0, -z]], sigma, [[1.0, 1.0, 1.0]], [opacity])
    out = rasterize(pos, scl, rot, col, alp, None, IDENTITY, np.zeros(3), fov, size, size)
    focal = size / 2 / np.tan(np.radians(fov) / 2)
    var = (focal * sigma / z) ** 2 + LOW_PASS
    ys, xs = np.mgrid[0:size, 0:size] + 0.5
    r2 = (xs - size / 2) ** 2 + (ys - size / 2) ** 2
    expected = np.minimum(0.99, opacity * np.exp(-0.5 * r2 / var))
    expected[expected < 1 / 255] = 0
    np.testing.assert_allclose(out.alpha, expected, atol=1e-9)
    np.testing.assert_allclose(out.depth[size // 2, size // 2], z, rtol=1e-6)


def test_two_gaussians_composite_in_depth_order() -> None:
    """At the shared centre pixel each alpha is exactly 0.6: C = 0.6 red + 0.4 * 0.6 blue, whatever the array order."""
    red, blue = [1.0, 0, 0], [0, 0, 1.0]
    for order in ([0, 1], [1, 0]):
        pos = np.array([[0, 0, -2.0], [0, 0, -4.0]])[order]
        cols = np.array([red, blue])[order]
        p, s, r, _, a = gaussians(pos, 0.2, cols, [0.6, 0.6])
        out = rasterize(p, s, r, cols, a, None, IDENTITY, np.zeros(3), 60.0, 33, 33)
        np.testing.assert_allclose(out.rgb[16, 16], [0.6, 0.0, 0.24], atol=1e-12)
        np.testing.assert_allclose(out.alpha[16, 16], 0.84, atol=1e-12)
        np.testing.assert_allclose(out.depth[16, 16], (0.6 * 2 + 0.24 * 4) / 0.84, rtol=1e-9)


def test_the_depth_order_is_distance_from_the_camera_the_same_in_every_direction() -> None:
    """Red straight ahead 2.0 m away, blue off-axis 1.95 m down the view but 2.04 m away: by view z blue
    would be in front, by distance (``SORT``) red is, in this view and in one turned towards blue. Each
    pixel is red's alpha of red plus blue's alpha of what red lets through. The fast rasteriser and the
    torch twin draw the same."""
    import torch
    from scipy.spatial.transform import Rotation

    from strata.ops import raster_fast as rf
    from strata.ops.raster_torch import render_dense
    from strata.ops.rasterize_reference import SORT

    assert SORT == "distance"
    pos = np.array([[0.0, 0, -2.0], [0.6, 0, -1.95]])
    p, s, r, c, a = gaussians(pos, 0.4, [[1.0, 0, 0], [0, 0, 1.0]], [0.6, 0.6])
    for yaw in (0.0, -17.0):  # straight ahead, then turned towards blue (17.1 degrees to the right)
        rot = Rotation.from_euler("y", yaw, degrees=True).as_matrix()
        out = rasterize(p, s, r, c, a, None, rot, np.zeros(3), 60.0, 33, 33)
        alone = [rasterize(p[k:k + 1], s[k:k + 1], r[k:k + 1], c[k:k + 1], a[k:k + 1], None, rot, np.zeros(3), 60.0, 33, 33).alpha
                 for k in (0, 1)]
        both = (alone[0] > 0.05) & (alone[1] > 0.05)
        assert both.sum() > 50
        np.testing.assert_allclose(out.rgb[..., 0][both], alone[0][both], atol=1e-9)  # red first: its own alpha
        np.testing.assert_allclose(out.rgb[..., 2][both], ((1 - alone[0]) * alone[1])[both], atol=1e-9)
        params = rf.GaussianParams.from_linear(p, s, r, c, a)
        cam = rf.RasterCamera.from_fov(rot, np.zeros(3), 60.0, 33, 33)
        np.testing.assert_allclose(rf.render(params, cam).rgb, out.rgb, atol=1e-6)
        dense, _ = render_dense(*(torch.as_tensor(getattr(params, k)) for k in ("means", "log_scales", "quats", "colors", "opacity_logits")),
                                rot, np.zeros(3), cam.focal, 33, 33)
        np.testing.assert_allclose(dense.detach().numpy(), out.rgb, atol=1e-6)


def test_behind_the_camera_is_not_drawn() -> None:
    p, s, r, c, a = gaussians([[0, 0, 3.0]], 0.3, [[1, 1, 1]], [0.9])
    out = rasterize(p, s, r, c, a, None, IDENTITY, np.zeros(3), 60.0, 16, 16)
    assert out.alpha.max() == 0


@pytest.fixture(scope="module")
def living_room(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("scene")
    cfg = PanoramaConfig(width=512, supersample=2)
    # furnished enough that views a metre out see behind things (since prompts are read as written, "a sofa
    # and a lamp" is a sofa and a lamp, and seed 1's views a metre out saw no disocclusion)
    write_panorama(folder, generate_panorama("a cozy living room with a sofa, an armchair, a coffee table and a lamp", 2, cfg), cfg)
    return folder


def test_baseline_is_faithful_from_the_centre_and_leaks_holes_off_centre(living_room: Path) -> None:
    config = EvalConfig(view_size=96, views_per_offset=2, baseline_width=384)
    report = evaluate_folder(living_room, config, sheet=True)
    base = report["baseline"]
    assert report["centre"] is None and "baseline" in report["note"]
    assert base["centre"]["psnr"] > 24 and base["centre"]["hole_fraction"] < 0.002
    assert base["offcentre"]["1.0"]["hole_fraction"] > 0.002, "the harness must see disocclusion holes"
    assert base["offcentre"]["1.0"]["hole_fraction"] > base["centre"]["hole_fraction"]
    assert base["offcentre"]["1.0"]["psnr"] < base["centre"]["psnr"]
    assert base["centre"]["depth_absrel"] < 0.05
    assert (living_room / "eval_contact_sheet.png").stat().st_size > 10_000
    assert (living_room / "baseline" / "scene.json").exists()
    groups = [v["group"] for v in report["views"]]
    assert groups.count("centre") == 6 and groups.count("0.25") == groups.count("1.0") == 2


def test_eval_cli_json_shape(living_room: Path) -> None:
    out = subprocess.run([sys.executable, "-m", "strata.cli", "eval", str(living_room), "--json", "--view-size", "48",
                          "--views", "1", "--baseline-width", "256", "--no-sheet"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert set(report) >= {"centre", "offcentre", "baseline"}
    for key in ("0.25", "0.5", "1.0"):
        assert set(report["baseline"]["offcentre"][key]) >= {"psnr", "ssim", "hole_fraction"}
    nr = report["no_reference"]  # the panorama scored; no bundle, so no views
    assert set(nr["panorama"]) == {"niqe", "brisque", "images"} and nr["views"] is None
    bad = subprocess.run([sys.executable, "-m", "strata.cli", "eval", str(living_room / "nothing")], capture_output=True, text=True)
    assert bad.returncode == 2 and "neither ground truth" in bad.stderr
