"""Numerical building blocks of the layered panorama: tangent views, Laplace fill (fast vs reference),
tangent-view depth fusion, the ONNX depth and panoptic adapters on tiny graphs built here, seam-aware
inpainting and the data-driven choice of the number of layers."""

from __future__ import annotations

import numpy as np
import pytest

from strata.backends.onnx import ModelError
from strata.backends.procedural.render import Camera
from strata.ops import fill
from strata.ops.depth_fusion import blend_views, solve_view_alignment
from strata.ops.manhattan import box_depth
from strata.ops.erp import erp_pixel_directions
from strata.ops.inpaint import inpaint_erp, telea_plain
from strata.ops.tangent import (TangentView, blend_weight, cube_views, erp_footprint, erp_to_view, sample_erp,
                                view_rotation, view_to_erp)


def smooth_erp(w: int, h: int) -> np.ndarray:
    """A smooth, seam-continuous colour field (a function of the direction)."""
    d = erp_pixel_directions(w, h)
    rgb = np.stack([0.5 + 0.4 * d[..., 0], 0.5 + 0.4 * d[..., 1], 0.5 + 0.4 * d[..., 2]], -1)
    return np.clip(rgb * 255 + 0.5, 0, 255).astype(np.uint8)


# --- tangent views -------------------------------------------------------------------------------

@pytest.mark.parametrize("yaw,pitch", [(0, 0), (90, 0), (-135, 20), (30, 89), (200, -60)])
def test_view_rotation_matches_the_renderer_camera(yaw, pitch):
    ours = view_rotation(TangentView(yaw, pitch, 90))
    theirs = Camera(yaw=yaw, pitch=pitch).rotation()
    np.testing.assert_allclose(ours, theirs, atol=1e-12)


def test_erp_to_view_and_back_reproduces_a_smooth_image():
    w, h = 256, 128
    erp = smooth_erp(w, h).astype(np.float32)
    for view in cube_views(100.0):
        face = erp_to_view(erp, view, 96)
        fp = erp_footprint(view, 96, w, h)
        back = view_to_erp(face, fp)
        inner = fp.inside & (fp.radius < 0.9)
        assert inner.sum() > 500
        assert np.abs(back[inner] - erp[inner]).max() < 6.0


def test_sampling_is_continuous_across_the_seam():
    w, h = 128, 64
    erp = smooth_erp(w, h).astype(np.float32)
    # directions just either side of the seam (theta = +-pi, looking down +Z)
    eps = 1e-3
    d = np.array([[np.sin(np.pi - eps), 0.0, -np.cos(np.pi - eps)], [np.sin(-np.pi + eps), 0.0, -np.cos(-np.pi + eps)]])
    a, b = sample_erp(erp, d[:, None, :])[:, 0]
    np.testing.assert_allclose(a, b, atol=1.0)


def test_cube_faces_cover_the_sphere_with_positive_weights():
    w, h = 128, 64
    total = sum(blend_weight(erp_footprint(v, 64, w, h)) for v in cube_views(100.0))
    assert (total > 0).all()


# --- Laplace fill ---------------------------------------------------------------------------------

def test_laplace_fill_matches_the_jacobi_reference_with_a_hole_across_the_seam():
    rng = np.random.default_rng(3)
    h, w = 24, 48
    values = rng.normal(size=(h, w))
    mask = np.zeros((h, w), bool)
    mask[5:15, -6:] = True
    mask[5:15, :5] = True  # the same hole, continuing across u = 0
    mask[0:3, 20:30] = True  # touching the north pole row
    fast = fill.laplace_fill(values, mask)
    slow = fill.laplace_fill_reference(values, mask)
    np.testing.assert_allclose(fast[mask], slow[mask], atol=1e-6)
    np.testing.assert_array_equal(fast[~mask], values[~mask])


def test_coarse_to_fine_path_agrees_with_the_direct_solve(monkeypatch):
    h, w = 128, 256
    yy, xx = np.mgrid[0:h, 0:w]
    values = np.sin(xx / 20.0) + np.cos(yy / 15.0)
    mask = np.zeros((h, w), bool)
    mask[30:90, 40:140] = True
    mask[10:50, 200:256] = True
    direct = fill.laplace_fill(values, mask)
    monkeypatch.setattr(fill, "MAX_DIRECT", 1000)
    multires = fill.laplace_fill(values, mask, cg_iterations=400)
    assert np.abs(multires - direct).max() < 1e-3 * np.ptp(values)


def test_a_barrier_is_neither_filled_nor_a_boundary():
    values = np.zeros((10, 20))
    values[:, :10] = 1.0  # left surface
    values[:, 10:] = 5.0  # right surface
    mask = np.zeros((10, 20), bool)
    mask[3:7, 6:10] = True  # a hole on the left surface, touching the right one
    barrier = np.zeros((10, 20), bool)
    barrier[:, 10:] = True
    out = fill.laplace_fill(values, mask, wrap=False, ignore=barrier)
    np.testing.assert_allclose(out[mask], 1.0, atol=1e-4)
    plain = fill.laplace_fill(values, mask, wrap=False)
    assert plain[mask].max() > 1.5  # without the barrier the right surface bleeds in


def test_fill_with_nothing_known_is_an_error():
    with pytest.raises(ValueError, match="fill"):
        fill.laplace_fill(np.zeros((4, 8)), np.ones((4, 8), bool))


# --- depth fusion ----------------------------------------------------------------------------------

def room_depth(w: int, h: int) -> np.ndarray:
    return box_depth(erp_pixel_directions(w, h), (-2.0, 3.0, -4.0, 2.5, 0.3), -1.6, 1.2)


def per_view_predictions(depth: np.ndarray, rng, size: int = 48):
    h, w = depth.shape
    preds, weights, truth = [], [], []
    for view in cube_views(110.0):
        s, t = rng.uniform(0.5, 2.0), rng.uniform(-0.2, 0.2)
        fp = erp_footprint(view, size, w, h)
        disp = 1.0 / depth
        pred = np.where(fp.inside, (disp - t) / s, 0.0)  # the model's unknown affine per view
        preds.append(pred)
        weights.append(blend_weight(fp))
        truth.append((s, t))
    return preds, weights, truth


def test_fusion_recovers_metric_depth_from_affine_ambiguous_views():
    rng = np.random.default_rng(0)
    depth = room_depth(128, 64)
    preds, weights, _ = per_view_predictions(depth, rng)
    reference = (1.0 / depth) * rng.uniform(0.9, 1.1, size=depth.shape)  # a noisy metric prior
    scales, shifts = solve_view_alignment(preds, weights, reference)
    fused = 1.0 / blend_views(preds, weights, scales, shifts)
    assert np.mean(np.abs(fused - depth) / depth) < 0.01


def test_fusion_without_a_reference_is_consistent_up_to_one_affine_map():
    rng = np.random.default_rng(1)
    depth = room_depth(128, 64)
    preds, weights, _ = per_view_predictions(depth, rng)
    scales, shifts = solve_view_alignment(preds, weights, None)
    fused_disp = blend_views(preds, weights, scales, shifts)
    a = np.stack([fused_disp.ravel(), np.ones(fused_disp.size)], 1)
    coef, *_ = np.linalg.lstsq(a, (1.0 / depth).ravel(), rcond=None)
    recovered = a @ coef
    assert np.max(np.abs(recovered - (1.0 / depth).ravel())) < 1e-6


# --- ONNX adapters on tiny graphs ------------------------------------------------------------------

def save_graph(path, name: str, nodes, inputs, outputs, inits) -> None:
    """A checked ONNX model (opset 18) from helper-API pieces, written to ``path``."""
    import onnx
    from onnx import helper

    model = helper.make_model(helper.make_graph(nodes, name, inputs, outputs, inits), opset_imports=[helper.make_opsetid("", 18)])
    model.ir_version = 9
    onnx.checker.check_model(model)
    onnx.save(model, str(path))


def tiny_depth_model(path, gain: float = 2.0, bias: float = 0.5) -> None:
    """input [N, 3, S, S] -> mean over channels * gain + bias, as [N, 1, S, S] "disparity"."""
    from onnx import TensorProto, helper

    x = helper.make_tensor_value_info("image", TensorProto.FLOAT, ["N", 3, "S", "S"])
    y = helper.make_tensor_value_info("disparity", TensorProto.FLOAT, ["N", 1, "S", "S"])
    nodes = [helper.make_node("ReduceMean", ["image", "axes"], ["m"], keepdims=1),
             helper.make_node("Mul", ["m", "gain"], ["g"]), helper.make_node("Add", ["g", "bias"], ["disparity"])]
    inits = [helper.make_tensor("axes", TensorProto.INT64, [1], [1]), helper.make_tensor("gain", TensorProto.FLOAT, [], [gain]),
             helper.make_tensor("bias", TensorProto.FLOAT, [], [bias])]
    save_graph(path, "tiny_depth", nodes, [x], [y], inits)


def test_onnx_depth_backend_runs_tangent_views_and_fuses_them(tmp_path):
    from strata.backends.onnx.depth import OnnxDepthConfig
    from strata.pipeline.depth import DepthConfig, estimate_depth

    model = tmp_path / "depth.onnx"
    tiny_depth_model(model)
    w, h = 256, 128
    depth = room_depth(w, h)
    grey = np.clip(255 * (0.4 / depth), 0, 255).astype(np.uint8)  # an image whose brightness is disparity
    rgb = np.repeat(grey[..., None], 3, axis=2)
    config = DepthConfig(backend="onnx", anchor="none", view_size=64,
                         onnx=OnnxDepthConfig(model=str(model), input_size=32, mean=(0, 0, 0), std=(1, 1, 1)))
    out = estimate_depth(rgb, config).depth
    # relative output (no anchor): 1 / depth must be an affine function of the true disparity
    a = np.stack([(1.0 / out).ravel(), np.ones(out.size)], 1)
    coef, *_ = np.linalg.lstsq(a, (1.0 / depth).ravel(), rcond=None)
    err = np.abs(a @ coef - (1.0 / depth).ravel())
    assert np.median(err) < 0.02 * np.ptp(1.0 / depth)
    # the seam: the first and last columns agree as closely as neighbouring interior columns
    seam = np.abs(np.log(out[:, 0]) - np.log(out[:, -1])).mean()
    interior = np.abs(np.diff(np.log(out), axis=1)).mean()
    assert seam <= 3 * interior + 1e-3


def test_a_missing_model_file_names_the_field(tmp_path):
    from strata.backends.onnx.depth import OnnxDepthConfig, OnnxDepthModel

    with pytest.raises(ModelError) as err:
        OnnxDepthModel(OnnxDepthConfig(model=str(tmp_path / "nope.onnx")))
    assert err.value.field == "depth.onnx.model"
    assert "nothing is downloaded" in str(err.value)


def tiny_panoptic_model(path, size: int) -> None:
    """Two queries: query 0 ("wall") claims reddish pixels, query 1 ("sofa") greenish ones."""
    from onnx import TensorProto, helper

    x = helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, size, size])
    logits = helper.make_tensor_value_info("class_logits", TensorProto.FLOAT, [1, 2, 3])
    masks = helper.make_tensor_value_info("mask_logits", TensorProto.FLOAT, [1, 2, size, size])
    weight = np.array([[10.0, -10.0, 0.0], [-10.0, 10.0, 0.0]], np.float32).reshape(2, 3, 1, 1)
    nodes = [helper.make_node("Conv", ["image", "w"], ["m4"]), helper.make_node("Squeeze", ["m4", "zero"], ["m3"]),
             helper.make_node("Unsqueeze", ["m3", "zero"], ["mask_logits"]),
             helper.make_node("Identity", ["cls"], ["class_logits"])]
    inits = [helper.make_tensor("w", TensorProto.FLOAT, weight.shape, weight.ravel()),
             helper.make_tensor("zero", TensorProto.INT64, [1], [0]),
             helper.make_tensor("cls", TensorProto.FLOAT, [1, 2, 3], [8.0, 0.0, 0.0, 0.0, 8.0, 0.0])]
    save_graph(path, "tiny_panoptic", nodes, [x], [logits, masks], inits)


def test_onnx_panoptic_backend_joins_an_asset_across_the_seam(tmp_path):
    from strata.backends.onnx.panoptic import OnnxPanopticConfig
    from strata.pipeline.depth import DepthConfig, estimate_depth
    from strata.pipeline.segment import SegmentConfig, segment

    model = tmp_path / "panoptic.onnx"
    tiny_panoptic_model(model, 64)
    w, h = 256, 128
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[..., 0] = 200
    rgb[50:90, -30:] = (0, 200, 0)  # a green "sofa" crossing u = 0
    rgb[50:90, :30] = (0, 200, 0)
    depth = estimate_depth(rgb, DepthConfig(smoothing="none"))
    config = SegmentConfig(backend="onnx", onnx=OnnxPanopticConfig(model=str(model), classes=("wall", "sofa"), input_size=64,
                                                                  mean=(0, 0, 0), std=(1, 1, 1)))
    seg = segment(rgb, depth, config)
    assets = seg.assets()
    assert [a.label for a in assets] == ["sofa"]  # one instance, not two halves
    sofa = seg.ids == assets[0].id
    assert sofa[70, 5] and sofa[70, -5]
    assert all(i.background for i in seg.instances if i.label == "wall")


# --- inpainting ------------------------------------------------------------------------------------

def test_wrap_padded_inpainting_beats_flat_telea_on_a_hole_across_the_seam():
    w, h = 256, 128
    rgb = smooth_erp(w, h)
    mask = np.zeros((h, w), bool)
    mask[40:80, -20:] = True
    mask[40:80, :20] = True
    truth = rgb.astype(np.float64)
    for method in ("membrane", "telea"):
        ours = inpaint_erp(rgb, mask, method)
        err = np.abs(ours[mask].astype(np.float64) - truth[mask]).mean()
        flat = np.abs(telea_plain(rgb, mask)[mask].astype(np.float64) - truth[mask]).mean()
        assert err < flat, method


def test_surface_guided_fill_does_not_bleed_across_surfaces():
    w, h = 256, 128
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[: h // 2] = (200, 220, 255)  # "sky"
    rgb[h // 2:] = (90, 80, 60)  # "ground"
    surfaces = np.zeros((h, w), np.uint8)
    surfaces[: h // 2] = 1
    rgb[40:90, 100:140] = (255, 0, 0)  # an asset standing across the horizon
    mask = np.zeros((h, w), bool)
    mask[40:90, 100:140] = True
    out = inpaint_erp(rgb, mask, "membrane", surfaces=surfaces)
    np.testing.assert_allclose(out[45, 120], (200, 220, 255), atol=2)
    np.testing.assert_allclose(out[85, 120], (90, 80, 60), atol=2)


def tiny_inpaint_model(path, size: int, fill_value: float = 0.25) -> None:
    """LaMa's contract: image [1, 3, S, S] in [0, 1] and mask [1, 1, S, S] -> image; fills with a constant."""
    from onnx import TensorProto, helper

    image = helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, size, size])
    mask = helper.make_tensor_value_info("mask", TensorProto.FLOAT, [1, 1, size, size])
    out = helper.make_tensor_value_info("inpainted", TensorProto.FLOAT, [1, 3, size, size])
    nodes = [helper.make_node("Sub", ["one", "mask"], ["keep"]), helper.make_node("Mul", ["image", "keep"], ["kept"]),
             helper.make_node("Mul", ["mask", "value"], ["filled"]), helper.make_node("Add", ["kept", "filled"], ["inpainted"])]
    inits = [helper.make_tensor("one", TensorProto.FLOAT, [], [1.0]), helper.make_tensor("value", TensorProto.FLOAT, [], [fill_value])]
    save_graph(path, "tiny_inpaint", nodes, [image, mask], [out], inits)


def test_onnx_inpainting_fills_each_hole_in_its_own_view(tmp_path):
    from strata.backends.onnx.inpaint import OnnxInpaintConfig
    from strata.pipeline.complete import CompleteConfig, complete_layers
    from strata.pipeline.layers import LayerPlan

    model = tmp_path / "lama.onnx"
    tiny_inpaint_model(model, 64)
    w, h = 256, 128
    rgb = smooth_erp(w, h)
    hole = np.zeros((h, w), bool)
    hole[50:70, 120:140] = True  # an asset in front
    hole[55:75, -6:] = True  # another, across the seam
    hole[55:75, :6] = True
    plan = LayerPlan(2, {2: 1}, {2: 3.0}, [3.0], [np.ones((h, w), bool), hole], [np.ones((h, w), bool), hole], {})
    config = CompleteConfig(method="onnx", shadow_band=-1, onnx=OnnxInpaintConfig(model=str(model), input_size=64))
    completion = complete_layers(rgb, plan, config)
    filled = completion.panoramas[0]
    assert [(r["layer"], r["method"]) for r in completion.holes] == [(1, "onnx"), (1, "onnx")]
    np.testing.assert_allclose(filled[hole].astype(float), 64.0, atol=2.0)  # the network's constant, in both holes
    np.testing.assert_array_equal(filled[~hole], rgb[~hole])
    with pytest.raises(ModelError, match="complete.onnx.model"):
        complete_layers(rgb, plan, CompleteConfig(method="onnx", onnx=OnnxInpaintConfig(model=str(tmp_path / "missing.onnx"))))


# --- the Gaussian selector -------------------------------------------------------------------------

def test_selector_finds_gaussians_in_front_of_a_new_layer_and_matches_the_reference():
    from strata.ops.erp import erp_pixel_directions
    from strata.ops.selector import blocking_gaussians, blocking_reference

    w, h = 128, 64
    dirs = erp_pixel_directions(w, h)
    depth = np.full((h, w), 2.0)
    mask = np.zeros((h, w), bool)
    mask[28:36, 60:68] = True  # the new layer: a patch at 2 m straight ahead
    ahead = dirs[32, 64]
    side = dirs[32, 10]
    positions = np.array([ahead * 5.0,  # the wall behind: not blocking
                          ahead * 1.5,  # in front of the patch: blocking
                          side * 1.5,  # in front, but elsewhere: not blocking
                          ahead * 5.0,  # behind, but so large it reaches past the patch: blocking
                          dirs[32, 70] * 1.0])  # just beside the patch, its footprint overlapping it: blocking
    scales = np.array([[0.05] * 3, [0.05] * 3, [0.05] * 3, [3.5] * 3, [0.08] * 3])
    fast = blocking_gaussians(positions, scales, depth, mask)
    slow = blocking_reference(positions, scales, depth, mask)
    assert slow.tolist() == [False, True, False, True, True]
    assert fast.tolist() == slow.tolist()


def test_selector_fast_path_agrees_with_brute_force_on_random_gaussians():
    from strata.ops.selector import blocking_gaussians, blocking_reference

    rng = np.random.default_rng(5)
    w, h = 96, 48
    depth = rng.uniform(1.5, 3.0, (h, w))
    mask = np.zeros((h, w), bool)
    mask[10:30, 20:50] = True
    mask[15:25, -5:] = True  # across the seam
    mask[15:25, :5] = True
    d = rng.normal(size=(400, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    positions = d * rng.uniform(1.0, 6.0, (400, 1))
    scales = rng.uniform(0.01, 0.3, (400, 3))
    fast = blocking_gaussians(positions, scales, depth, mask)
    slow = blocking_reference(positions, scales, depth, mask)
    assert slow.sum() > 20
    assert (fast | ~slow).all()  # every true blocker is found
    coarse = blocking_gaussians(positions, scales, depth, mask, refine=False)
    assert (coarse | ~slow).all() and coarse.sum() >= fast.sum()  # the pyramid alone: a superset
    assert (fast & ~slow).sum() <= 0.02 * len(slow)  # refined: the reference, up to pixel rounding


def test_the_incremental_max_pyramid_equals_dilating_each_level_from_scratch():
    from strata.ops.selector import _max_pyramid, _max_pyramid_reference, level_radii

    rng = np.random.default_rng(2)
    for h, w, largest in ((16, 32, 40), (48, 96, 60)):  # radii past the width: windows that wrap all the way round
        values = np.where(rng.uniform(size=(h, w)) < 0.02, rng.uniform(1, 10, (h, w)), 0).astype(np.float32)
        values[:, 0] = values[:, -1] = 0
        values[h // 2, 0] = 7.0  # on the seam
        for fast, slow in zip(_max_pyramid(values, level_radii(largest)), _max_pyramid_reference(values, level_radii(largest))):
            assert np.array_equal(fast, slow)


def test_membrane_on_a_coarse_grid_is_close_to_the_full_solve(monkeypatch):
    from strata.ops import inpaint

    w, h = 256, 128
    rgb = smooth_erp(w, h)
    mask = np.zeros((h, w), bool)
    mask[30:100, 60:200] = True
    full = inpaint.inpaint_erp(rgb, mask, "membrane")
    monkeypatch.setattr(fill, "MAX_DIRECT", 1500)  # force the coarse path (factor 3)
    coarse = inpaint.inpaint_erp(rgb, mask, "membrane")
    diff = np.abs(coarse[mask].astype(float) - full[mask].astype(float))
    assert diff.mean() < 1.5 and diff.max() < 8


def test_atomic_writes_get_the_usual_file_permissions(tmp_path):
    import os

    from strata.bundle.atomic import write_bytes_atomic

    write_bytes_atomic(tmp_path / "a.bin", b"x")
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "a.bin").stat().st_mode & 0o777 == 0o666 & ~mask


def test_a_depth_at_the_camera_is_lifted_out_to_the_nearest_distance_on_its_own_ray():
    """A misread depth of a few centimetres gave Gaussians whose footprint was under SPZ's 0.24 mm
    position step: stored, they no longer tiled their pixels (holes at the capture point). Such points
    move out along their own rays to NEAREST, so the capture view is whole after the SPZ round trip."""
    from strata.bundle.io import as_stored
    from strata.eval.capture import capture_fidelity
    from strata.pipeline.lift import NEAREST, LiftConfig, lift_layers

    w, h = 512, 256
    depth = room_depth(w, h)
    depth[100:150, 200:300] = 0.06
    rgb = smooth_erp(w, h)
    lifted = lift_layers([rgb], [depth], [np.ones((h, w), bool)], LiftConfig(detail=0.0))[0]
    assert lifted.report["moved_out_to_nearest"] == 50 * 100
    r = np.linalg.norm(lifted.splats.positions, axis=1)
    assert r.min() >= NEAREST - 1e-6
    score = capture_fidelity(as_stored(lifted.splats, "spz"), rgb)
    assert score["holes"] == 0.0 and score["psnr_min"] > 25.0


def test_lifting_is_pixel_tight_adaptive_and_capped_in_width():
    from strata.pipeline.lift import LiftConfig, lift_layers

    w, h = 256, 128
    depth = room_depth(w, h)
    rgb = smooth_erp(w, h)
    everything = np.ones((h, w), bool)
    tight = lift_layers([rgb], [depth], [everything], LiftConfig(detail=0.0))[0]
    assert tight.splats.count >= 0.95 * w * h  # one per pixel (minus stretched points)
    # every Gaussian sits on the surface it came from; the backdrop (the first ones) lies behind it on purpose
    back = tight.report["backdrop"]
    assert 0 < back <= (w // 8) * (h // 8)
    r = np.linalg.norm(tight.splats.positions[back:], axis=1)
    assert r.min() > 0.5 and r.max() < 8.0
    coarse = lift_layers([rgb], [depth], [everything], LiftConfig(detail=12.0))[0]
    assert coarse.splats.count < 0.3 * tight.splats.count  # smooth walls become few, large Gaussians
    assert coarse.splats.scales[coarse.report["backdrop"]:].max() > 4 * tight.splats.scales[back:].max()
    capped = lift_layers([rgb], [depth], [everything], LiftConfig(detail=0.0, max_width=128))[0]
    assert capped.splats.count <= 0.3 * tight.splats.count


def test_complete_and_lift_configs_raise_stage_errors_naming_the_field():
    from strata.pipeline.complete import CompleteConfig
    from strata.pipeline.errors import StageError
    from strata.pipeline.lift import LiftConfig
    for config, field in ((CompleteConfig(method="paint"), "complete.method"), (CompleteConfig(pole_latitude=10), "complete.pole_latitude"),
                          (CompleteConfig(guide="x"), "complete.guide"), (LiftConfig(detail=-1), "lift.detail"),
                          (LiftConfig(max_level=9), "lift.max_level"), (LiftConfig(max_width=63), "lift.max_width"),
                          (LiftConfig(opacity=1.0), "lift.opacity")):
        with pytest.raises(StageError, match=f"^{field}: ") as err:
            config.validate()
        assert err.value.field == field
