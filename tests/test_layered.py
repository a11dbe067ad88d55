"""The layered panorama end to end, measured against the procedural ground truth, and its failure cases."""

from __future__ import annotations

import json

import numpy as np
import pytest

from strata.eval.layered import completion_metrics, depth_metrics, segmentation_metrics
from strata.ops.depth_prior import PriorParams
from strata.pipeline.align import AlignConfig
from strata.pipeline.depth import DepthConfig, DepthError, check_depth, estimate_depth
from strata.pipeline.errors import StageError
from strata.pipeline.layered import LayeredConfig, build_layered_panorama, read_layered, write_layered
from strata.pipeline.layers import LayerConfig, LayerError, plan_layers
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, read_ground_truth, write_panorama
from strata.pipeline.segment import Instance, Segmentation

WIDTH = 512


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    out = {}
    for name, prompt in (("bedroom", "a bedroom with a bed, a nightstand, a wardrobe and a lamp"),
                         ("street", "a city street with trees and benches")):
        folder = tmp_path_factory.mktemp(name)
        config = PanoramaConfig(width=WIDTH, supersample=2)
        write_panorama(folder, generate_panorama(prompt, 7, config), config)
        out[name] = folder
    return out


def load(folder):
    from PIL import Image

    with Image.open(folder / "panorama.png") as im:
        rgb = np.asarray(im.convert("RGB"))
    desc, depth, ids = read_ground_truth(folder)
    rows = json.loads((folder / "ground_truth" / "instances.json").read_text())
    return rgb, desc, depth, ids, rows


# the street's bound, given the true camera height: 0.071 measured since the outdoor sky is regrown with
# its own smoothness (0.29 before: the houses' shaded walls joined the sky at 1500 m); outdoors the camera
# height is read from a house's door (strata.ops.facade_doors: 1.68 m for 1.94 here, the houses standing on a
# 0.12 m sidewalk and their door 1.95-2.2 m against a 2.05 m prior), the shape tested given the true height
@pytest.mark.parametrize("name,absrel,delta1", [("bedroom", 0.12, 0.85), ("street", 0.12, 0.9)])
def test_geometric_depth_is_close_to_the_ground_truth(scenes, name, absrel, delta1):
    """Indoors the camera height is measured (floor-ceiling ratio); outdoors a door in a facade measures it
    (the estimator says so); the street's shape is tested given the capture's height (as a user or the
    generator's prompt words would give it)."""
    rgb, desc, gt, _, _ = load(scenes[name])
    result = estimate_depth(rgb)
    assert result.indoor == (name == "bedroom")
    if name == "street":
        assert result.cues[-1]["decided"] == "facade door height"
        assert abs(result.camera_height - desc.camera_height) < 0.2 * desc.camera_height
        without = estimate_depth(rgb, DepthConfig(prior=PriorParams(facade_doors=False)))
        default = next(c for c in without.cues if c.get("cue") == "default")
        assert "outdoors nothing in the image measured the camera height" in default["note"]
        result = estimate_depth(rgb, DepthConfig(prior=PriorParams(camera_height=desc.camera_height)))
    else:
        assert result.cues[-1]["decided"] == "floor-ceiling ratio"
        assert abs(result.camera_height - desc.camera_height) < 0.15 * desc.camera_height
    m = depth_metrics(result.depth, gt)
    assert m["absrel"] < absrel and m["delta1"] > delta1, m


def test_the_layered_stack_is_written_read_back_and_honours_its_invariants(scenes, tmp_path):
    rgb, desc, _, ids, rows = load(scenes["bedroom"])
    config = LayeredConfig()
    layered = build_layered_panorama(rgb, config)
    assert layered.count >= 2
    out = write_layered(tmp_path, layered, config)
    stored = read_layered(tmp_path)
    assert len(stored.rgb) == layered.count == stored.manifest["count"]
    np.testing.assert_array_equal(stored.rgb[0], layered.rgb[0])
    np.testing.assert_array_equal(stored.depth[-1], layered.depth[-1])
    assert (out / "contact_sheet.png").is_file()
    assert stored.manifest["choice"]["chosen"] == layered.count - 1
    # the reference layer is the input; the background has no asset left in the masks' raw pixels
    np.testing.assert_array_equal(layered.rgb[-1], rgb)
    for layer in range(1, layered.count):
        asset = layered.plan.raw_masks[layer]
        assert (layered.depth[layer - 1][asset] >= layered.depth[layer][asset]).all()  # never in front of the removed asset
        assert np.isfinite(layered.depth[layer - 1]).all()
    rows_c = completion_metrics(layered, desc, ids, rows)
    weighted = lambda key: sum(r[key] * r["pixels"] for r in rows_c if "psnr" in r) / sum(r["pixels"] for r in rows_c if "psnr" in r)  # noqa: E731
    # behind furniture on plain walls a mean colour is a strong baseline (this room's, seed 7 since the
    # generator varies rooms: 22.7 dB against 22.8): never clearly worse; flat Telea is beaten clearly
    assert weighted("psnr") > weighted("psnr_mean_fill") - 0.5
    assert weighted("psnr") > weighted("psnr_telea_flat") + 1.0
    assert all(r["violations"] == 0 for r in rows_c if "violations" in r)


def test_segmentation_recovers_street_assets(scenes):
    rgb, _, _, ids, rows = load(scenes["street"])
    layered = build_layered_panorama(rgb)
    m = segmentation_metrics(layered.segmentation.ids, ids, rows, min_pixels=int(2e-4 * ids.size))
    assert m["assets"] > 0 and m["mean_best_iou"] > 0.3, m


def test_oracle_ablation_reads_ground_truth_only_when_asked(scenes):
    from strata.eval.layered import oracle_for
    from strata.pipeline.segment import SegmentConfig

    rgb, _, gt, ids, _ = load(scenes["street"])
    oracle = oracle_for(scenes["street"], {"depth", "segment"})
    config = LayeredConfig(depth=DepthConfig(backend="oracle"), segment=SegmentConfig(backend="oracle"))
    layered = build_layered_panorama(rgb, config, oracle)
    np.testing.assert_allclose(layered.depth_result.depth, np.minimum(gt, 1500.0))
    assert {i.id for i in layered.segmentation.instances} >= set(np.unique(ids).tolist()) - {0}
    with pytest.raises(DepthError, match="oracle"):
        build_layered_panorama(rgb, config)  # the oracle backends without ground truth: an error, not a guess


# --- the number of layers ---------------------------------------------------------------------------

def fake_segmentation(depths: list[float], h: int = 64, w: int = 128):
    """Assets as vertical stripes at the given depths, background elsewhere."""
    ids = np.ones((h, w), np.int32)
    depth = np.full((h, w), 50.0, np.float32)
    instances = [Instance(1, "wall", True, 0)]
    for k, d in enumerate(depths):
        x0 = 4 + 10 * k
        ids[20:40, x0:x0 + 6] = k + 2
        depth[20:40, x0:x0 + 6] = d
        instances.append(Instance(k + 2, "object", False, 120))
    return Segmentation(ids, instances, "test", 0.0), depth


@pytest.mark.parametrize("depths,expected", [([], 1), ([3.0], 2), ([3.0, 3.1, 2.9, 3.05], 2), ([2.0, 2.1, 6.0, 6.3], 3),
                                              ([1.5, 4.0, 11.0, 30.0], 5), ([1.5, 4.0, 11.0, 30.0, 80.0, 200.0], 5)])
def test_the_number_of_layers_follows_the_depth_gaps(depths, expected):
    seg, depth = fake_segmentation(depths)
    plan = plan_layers(seg, depth, LayerConfig(max_layers=4))
    assert plan.count == expected
    if depths:
        assert plan.centres == sorted(plan.centres, reverse=True)  # far to near
        nearest = min(range(len(depths)), key=lambda k: depths[k])
        assert plan.asset_layer[nearest + 2] == plan.count - 1  # the nearest asset is in the top layer


def test_layer_config_is_validated():
    seg, depth = fake_segmentation([2.0])
    with pytest.raises(LayerError, match="layers.min_gap"):
        plan_layers(seg, depth, LayerConfig(min_gap=1.0))
    with pytest.raises(LayerError, match="depth"):
        plan_layers(seg, depth[:10], LayerConfig())


# --- stability -------------------------------------------------------------------------------------

def sky_gradient(w: int) -> np.ndarray:
    h = w // 2
    t = np.linspace(0, 1, h)[:, None, None]
    return np.broadcast_to((np.array([90, 140, 230]) * (1 - t) + np.array([200, 220, 240]) * t), (h, w, 3)).astype(np.uint8).copy()


@pytest.mark.parametrize("image", ["sky", "constant", "tiny", "noise"])
def test_degenerate_panoramas_give_a_valid_stack(image):
    rng = np.random.default_rng(0)
    rgb = {"sky": lambda: sky_gradient(256), "constant": lambda: np.full((128, 256, 3), 127, np.uint8),
           "tiny": lambda: rng.integers(0, 255, (32, 64, 3), dtype=np.uint8),
           "noise": lambda: rng.integers(0, 255, (128, 256, 3), dtype=np.uint8)}[image]()
    layered = build_layered_panorama(rgb)
    assert layered.count >= 1
    for d in layered.depth:
        assert d.shape == rgb.shape[:2] and np.isfinite(d).all() and (d > 0).all()
    if image in ("sky", "constant"):
        assert layered.count == 1 and not layered.segmentation.assets()


def test_one_asset_covering_most_of_the_view():
    rgb = sky_gradient(256)
    rgb[20:120, 10:230] = (150, 60, 40)  # a wall-sized block in front
    rgb[64:] = np.maximum(rgb[64:], 0)
    layered = build_layered_panorama(rgb)
    assert np.isfinite(layered.depth[0]).all()
    assert all(np.isfinite(p).all() for p in layered.rgb)


def test_bad_inputs_are_clear_errors():
    with pytest.raises(DepthError, match="2:1"):
        build_layered_panorama(np.zeros((100, 100, 3), np.uint8))
    with pytest.raises(DepthError, match="uint8"):
        build_layered_panorama(np.zeros((64, 128, 3), np.float32))
    bad = np.ones((4, 8))
    bad[1, 1] = np.nan
    with pytest.raises(DepthError, match="NaN"):
        check_depth(bad)
    bad[1, 1] = -1
    with pytest.raises(DepthError, match="<= 0"):
        check_depth(bad)
    inf = np.ones((4, 8))
    inf[0] = np.inf  # nothing hit (sky): the documented repair clamps it
    assert check_depth(inf, max_distance=1500.0).max() == 1500.0
    with pytest.raises(DepthError, match="depth.backend"):
        estimate_depth(np.zeros((64, 128, 3), np.uint8), DepthConfig(backend="midas"))


LARGE_SCRIPT = r"""
import resource, sys, numpy as np
from strata.pipeline.layered import build_layered_panorama
w, h = 4096, 2048
rgb = np.empty((h, w, 3), np.uint8)
t = np.linspace(0, 1, h)[:, None, None]
rgb[:] = (np.array([120, 160, 230]) * (1 - t) + np.array([210, 225, 240]) * t).astype(np.uint8)
rgb[h // 2:] = (96, 88, 70)  # ground
rng = np.random.default_rng(0)
for k in range(12):  # assets standing on the ground at several distances
    x, bw, top = int(rng.integers(0, w - 300)), int(rng.integers(60, 300)), int(h // 2 - rng.integers(40, 400))
    rgb[top:h // 2 + int(rng.integers(20, 200)), x:x + bw] = rng.integers(0, 255, 3)
layered = build_layered_panorama(rgb)
assert all(np.isfinite(d).all() for d in layered.depth)
print(layered.count, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)
"""


def test_a_4096_panorama_stays_within_a_memory_bound():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", LARGE_SCRIPT], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    count, peak_mib = map(int, r.stdout.split())
    assert count >= 2
    assert peak_mib < 3072, f"peak RSS {peak_mib} MiB"  # 4096x2048: ~25 MB per RGB copy; the stages keep a few dozen


def test_bad_align_config_and_foreign_manifest_name_the_field(tmp_path):
    for config, field in ((AlignConfig(method="nearest"), "align.method"), (AlignConfig(margin=1.0), "align.margin")):
        with pytest.raises(StageError, match=f"^{field}: ") as err:
            config.validate()
        assert err.value.field == field
    (tmp_path / "layers").mkdir()
    (tmp_path / "layers" / "layers.json").write_text(json.dumps({"format": "strata-layers/0", "layers": []}))
    with pytest.raises(StageError, match="^format: .*layers.json has format 'strata-layers/0', expected") as err:
        read_layered(tmp_path)
    assert err.value.field == "format"
