"""The compiled rasteriser against the slow references: forward against rasterize_reference,
gradients against torch autograd through the dense torch twin, and that twin against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from strata.ops import raster_fast as rf
from strata.ops.raster_torch import render_dense
from strata.ops.rasterize_reference import rasterize as rasterize_reference
from strata.ops.tangent import TangentView, view_rotation


def random_scene(rng: np.random.Generator, n: int) -> dict:
    """Gaussians in front of a camera at the origin, with some behind it, some huge, some tiny, some past the image edges."""
    pos = rng.normal(size=(n, 3)) * [1.5, 1.5, 1.0] + [0.0, 0.0, -4.0]
    k = max(1, n // 20)
    pos[:k, 2] = rng.uniform(0.2, 2.0, k)  # behind the camera
    pos[k:2 * k, :2] *= 3.0  # around and past the image edges
    scales = np.exp(rng.normal(-2.5, 0.7, size=(n, 3)))
    scales[2 * k:3 * k] *= 40.0  # huge (footprints larger than the image, grazing ones clamped by the Jacobian limit)
    scales[3 * k:4 * k] *= 0.005  # tiny: only the low-pass filter gives them a footprint
    return {"positions": pos, "scales": scales, "rotations": rng.normal(size=(n, 4)),
            "colors": rng.uniform(-0.1, 1.1, size=(n, 3)), "alphas": rng.uniform(0.02, 1.0, size=n)}


@pytest.mark.parametrize("seed,size,view", [(0, (48, 40), TangentView(0, 0, 60)), (1, (64, 64), TangentView(35, -20, 90)),
                                            (2, (33, 47), TangentView(-120, 60, 75))])
def test_forward_matches_reference(seed, size, view):
    rng = np.random.default_rng(seed)
    s = random_scene(rng, 600)
    rot = view_rotation(view)
    s["positions"] = s["positions"] @ rot.T + [0.1, -0.2, 0.05]  # the same scene turned into the view, camera moved off the origin
    cam_pos = np.array([0.1, -0.2, 0.05])
    w, h = size
    bg = (0.2, 0.3, 0.4)
    ref = rasterize_reference(s["positions"], s["scales"], s["rotations"], s["colors"], s["alphas"], None, rot, cam_pos, view.fov, w, h, bg)
    out = rf.rasterize(s["positions"], s["scales"], s["rotations"], s["colors"], s["alphas"], rot, cam_pos, view.fov, w, h, bg)
    assert ref.rgb.std() > 0.05 and (np.abs(ref.depth[~np.isnan(ref.depth)] - ref.depth[0, 0]) > 0.1).any()  # not one flat colour
    np.testing.assert_allclose(out.rgb, ref.rgb, atol=1e-4, rtol=0)
    np.testing.assert_allclose(out.alpha, ref.alpha, atol=1e-4, rtol=0)
    assert np.array_equal(np.isnan(out.depth), np.isnan(ref.depth))
    np.testing.assert_allclose(out.depth[~np.isnan(ref.depth)], ref.depth[~np.isnan(ref.depth)], rtol=1e-4)


def test_opaque_stack_stops_at_the_transmittance_floor():
    """Ten opaque Gaussians on one ray: only the first two count (T < 1e-4 after two at 0.99)."""
    n = 10
    pos = np.stack([np.zeros(n), np.zeros(n), -2.0 - 0.1 * np.arange(n)], 1)
    colors = np.zeros((n, 3))
    colors[2:] = 1.0  # everything past the second would show as white
    kw = dict(scales=np.full((n, 3), 0.5), rotations=np.tile([0, 0, 0, 1.0], (n, 1)), colors=colors, alphas=np.full(n, 0.999),
              cam_rotation=np.eye(3), cam_position=np.zeros(3), fov_y_deg=60.0, width=16, height=16)
    out = rf.rasterize(pos, **kw)
    ref = rasterize_reference(pos, sh=None, **kw)
    np.testing.assert_allclose(out.rgb, ref.rgb, atol=1e-9)
    assert out.rgb[8, 8].max() < 1e-3


def test_empty_and_invisible_scenes_render_the_background():
    cam = rf.RasterCamera.from_fov(np.eye(3), np.zeros(3), 60.0, 20, 10)
    empty = rf.GaussianParams(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0))
    out = rf.render(empty, cam, (0.1, 0.2, 0.3))
    np.testing.assert_allclose(out.rgb, np.broadcast_to([0.1, 0.2, 0.3], (10, 20, 3)))
    grads = rf.render_backward(out, np.ones((10, 20, 3)))
    assert grads.means.shape == (0, 3)
    behind = rf.GaussianParams(np.array([[0.0, 0.0, 3.0]]), np.full((1, 3), -1.0), np.array([[0, 0, 0, 1.0]]), np.ones((1, 3)), np.array([3.0]))
    out = rf.render(behind, cam)
    assert out.alpha.max() == 0
    assert np.all(rf.render_backward(out, np.ones((10, 20, 3))).means == 0)


def test_bad_shapes_name_the_field():
    cam = rf.RasterCamera.from_fov(np.eye(3), np.zeros(3), 60.0, 8, 8)
    bad = rf.GaussianParams(np.zeros((2, 3)), np.zeros((2, 2)), np.zeros((2, 4)), np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="log_scales"):
        rf.render(bad, cam)
    ok = rf.GaussianParams(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0))
    with pytest.raises(ValueError, match="grad_rgb"):
        rf.render_backward(rf.render(ok, cam), np.zeros((4, 4, 3)))


def _small_scene(seed: int, n: int = 300):
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3)) * [1.0, 1.0, 0.5] + [0.0, 0.0, -3.0]
    pos[:10, 2] = 1.0  # behind
    pos[10:20, :2] *= 2.5  # grazing the edges (some clamped by the Jacobian limit)
    log_scales = rng.normal(-2.3, 0.5, size=(n, 3))
    log_scales[20:24] += 3.0  # large
    return (pos, log_scales, rng.normal(size=(n, 4)), rng.uniform(-0.05, 1.0, size=(n, 3)), rng.normal(0.0, 1.5, size=n)), rng


@pytest.mark.parametrize("seed", [3, 4])
def test_gradients_match_torch_autograd(seed):
    arrays, rng = _small_scene(seed)
    w = h = 32
    rot = view_rotation(TangentView(10, 5, 60))
    cam_pos = np.array([0.1, -0.05, 0.0])
    arrays = (arrays[0] @ rot.T,) + arrays[1:]
    cam = rf.RasterCamera.from_fov(rot, cam_pos, 60.0, w, h)
    bg = (0.2, 0.3, 0.4)
    out = rf.render(rf.GaussianParams(*arrays), cam, bg)
    upstream = rng.normal(size=(h, w, 3))
    grads = rf.render_backward(out, upstream)
    tensors = [torch.tensor(a, dtype=torch.float64, requires_grad=True) for a in arrays]
    rgb, _ = render_dense(*tensors, rot, cam_pos, cam.focal, w, h, bg)
    np.testing.assert_allclose(out.rgb, rgb.detach().numpy(), atol=1e-10)
    (rgb * torch.from_numpy(upstream)).sum().backward()
    for name, t in zip(["means", "log_scales", "quats", "colors", "opacity_logits"], tensors):
        mine = getattr(grads, name)
        theirs = t.grad.numpy()
        assert np.abs(theirs).max() > 1e-3, name  # the scene exercises this gradient
        np.testing.assert_allclose(mine, theirs, atol=1e-8 * max(1.0, np.abs(theirs).max()), rtol=1e-6, err_msg=name)
    # without the geometry's chain (the capture refinement's backward): the other groups to the bit, means and quats zero
    partial = rf.render_backward(out, upstream, geometry=False)
    for name in ("log_scales", "colors", "opacity_logits", "mean2d"):
        assert np.array_equal(getattr(partial, name), getattr(grads, name)), name
    assert not partial.means.any() and not partial.quats.any()


def test_torch_twin_matches_finite_differences():
    """The twin's autograd against central differences (float64) on a few parameters of each kind."""
    arrays, rng = _small_scene(5, n=60)
    w = h = 24
    rot, cam_pos = np.eye(3), np.zeros(3)
    cam = rf.RasterCamera.from_fov(rot, cam_pos, 60.0, w, h)
    upstream = torch.from_numpy(rng.normal(size=(h, w, 3)))

    def loss(arrs):
        rgb, _ = render_dense(*[torch.as_tensor(a) for a in arrs], rot, cam_pos, cam.focal, w, h, (0.2, 0.3, 0.4))
        return (rgb * upstream).sum()
    tensors = [torch.tensor(a, requires_grad=True) for a in arrays]
    loss(tensors).backward()
    fast = rf.render_backward(rf.render(rf.GaussianParams(*arrays), cam, (0.2, 0.3, 0.4)), upstream.numpy())
    eps = 1e-6
    checked = 0
    for k, name in enumerate(["means", "log_scales", "quats", "colors", "opacity_logits"]):
        g = tensors[k].grad.numpy().reshape(-1)
        for flat in np.argsort(-np.abs(g))[:4]:  # the largest gradients: Gaussians that matter in this view
            plus = [a.copy() for a in arrays]
            minus = [a.copy() for a in arrays]
            plus[k].reshape(-1)[flat] += eps
            minus[k].reshape(-1)[flat] -= eps
            fd = (loss(plus).item() - loss(minus).item()) / (2 * eps)
            assert fd == pytest.approx(g[flat], rel=1e-4, abs=1e-6), (name, flat)
            assert getattr(fast, name).reshape(-1)[flat] == pytest.approx(fd, rel=1e-4, abs=1e-6), (name, flat)
            checked += 1
    assert checked == 20


def test_the_frustum_clamp_and_low_pass_are_defined_once():
    """Every Python rasteriser reads FRUSTUM_CLAMP and LOW_PASS from rasterize_reference: the numbers
    appear as literals only in their definitions (the web renderers pin them too: raster-constants.test.ts)."""
    import ast
    from pathlib import Path

    import strata.ops.rasterize_reference as ref
    ops = Path(ref.__file__).parent
    found = []
    for name in ("rasterize_reference", "raster_project", "raster_forward", "raster_backward", "raster_fast", "raster_torch", "raster_weights"):
        tree = ast.parse((ops / f"{name}.py").read_text())
        definitions = {id(n.value) for n in tree.body if isinstance(n, ast.Assign) and isinstance(n.value, ast.Constant)
                       and n.targets[0].id in ("FRUSTUM_CLAMP", "LOW_PASS")}
        found += [(name, n.lineno, n.value) for n in ast.walk(tree) if isinstance(n, ast.Constant)
                  and n.value in (ref.FRUSTUM_CLAMP, ref.LOW_PASS) and id(n) not in definitions and not isinstance(n.value, bool)]
    assert found == []
