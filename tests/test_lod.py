"""Level of detail (bundle/lod.py): the vectorised moment matching against its reference, the octree
groups, the levels written into a bundle, and scene.json's lod rules in the Python validator."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from strata.bundle.errors import BundleFormatError
from strata.bundle.io import read_splats
from strata.bundle.lod import LodConfig, build_levels, covariances, merge_groups, merge_groups_reference, octree_groups
from strata.bundle.manifest import read_manifest, validate_manifest
from strata.bundle.scene_bundle import write_layer_bundle
from strata.bundle.splats import Splats


def random_splats(n: int, seed: int = 0, sh: int = 3) -> Splats:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    return Splats(rng.uniform(-2, 2, (n, 3)), rng.uniform(0.005, 0.05, (n, 3)), q / np.linalg.norm(q, axis=1, keepdims=True),
                  rng.uniform(0, 1, (n, 3)), rng.uniform(0, 1, n), rng.normal(0, 0.1, (n, sh, 3)))


def test_fast_merge_equals_reference():
    s = random_splats(400)
    s.alphas[:3] = 0  # a group may hold fully transparent Gaussians
    groups = octree_groups(s.positions, 6)
    for spread in (1.0, 3.0):
        fast, ref = merge_groups(s, groups, spread), merge_groups_reference(s, groups, spread)
        assert fast.count == ref.count == groups.max() + 1
        for name in ("positions", "colors", "alphas", "sh"):
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-5, atol=1e-6, err_msg=name)
        # rotation and scale are one eigendecomposition: compare the covariances they stand for
        np.testing.assert_allclose(covariances(fast), covariances(ref), rtol=1e-4, atol=1e-10)


def test_parent_covers_its_children():
    s = random_splats(300, seed=1)
    groups = octree_groups(s.positions, 8)
    parents = merge_groups(s, groups)
    pc = covariances(parents)
    cc = covariances(s)
    for j in range(parents.count):
        members = np.flatnonzero(groups == j)
        lo, hi = s.positions[members].min(0), s.positions[members].max(0)
        assert np.all(parents.positions[j] >= lo - 1e-5) and np.all(parents.positions[j] <= hi + 1e-5)
        # the parent's spread along any child's axis is at least that child's weighted share: here, its
        # variance is at least the smallest member variance along each axis
        assert np.all(np.diag(pc[j]) >= np.min([np.diag(cc[i]) for i in members], 0) * (1 - 1e-4))
    # a group of one is its Gaussian unchanged
    single = merge_groups(s, np.arange(s.count))
    np.testing.assert_allclose(covariances(single), cc, rtol=1e-4, atol=1e-10)
    np.testing.assert_allclose(single.positions, s.positions, atol=1e-6)
    np.testing.assert_allclose(single.alphas, np.minimum(1, s.alphas), atol=1e-5)


def test_opaque_tiles_stay_opaque_and_mass_is_kept():
    # a 2 x 2 tile of touching opaque surfels merges into one opaque surfel; faint far-apart ones into a faint one
    pos = np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.02, 0], [0.02, 0.02, 0]], np.float64)
    flat = np.tile([[0.01, 0.01, 1e-4]], (4, 1))
    quats = np.tile([[0, 0, 0, 1.0]], (4, 1))
    tile = Splats(pos, flat, quats, np.full((4, 3), 0.5), np.full(4, 0.9))
    merged = merge_groups(tile, np.zeros(4, np.int64))
    assert merged.alphas[0] == pytest.approx(1.0)
    # with the spread widened (k = 3) the 2 x 2 tile's parent reaches its children's centres at 1 sigma
    wide = merge_groups(tile, np.zeros(4, np.int64), 3.0)
    assert np.sort(wide.scales[0])[1:] == pytest.approx([np.sqrt(0.01**2 + 3 * 0.01**2)] * 2, rel=1e-3)
    sparse = Splats(pos * 10, flat, quats, np.full((4, 3), 0.5), np.full(4, 0.9))
    m2 = merge_groups(sparse, np.zeros(4, np.int64))
    std = np.sort(m2.scales[0])
    assert m2.alphas[0] * std[1] * std[2] == pytest.approx(4 * 0.9 * 0.01 * 0.01, rel=1e-3)


def test_octree_groups_are_small_compact_cells():
    s = random_splats(5000, seed=2)
    groups = octree_groups(s.positions, 16)
    sizes = np.bincount(groups)
    assert sizes.min() >= 1 and sizes.max() <= 16
    assert set(np.unique(groups)) == set(range(groups.max() + 1))
    # compact: a group's extent is far below the scene's (4 m)
    spans = [np.ptp(s.positions[groups == g], 0).max() for g in range(0, groups.max() + 1, 50)]
    assert np.median(spans) < 0.6
    # identical positions (more than max_children of them) still get groups
    dup = octree_groups(np.zeros((40, 3), np.float32), 16)
    assert (dup >= 0).all()


def test_levels_shrink_to_a_coarse_top():
    s = random_splats(20000, seed=3, sh=0)
    levels = build_levels(s, LodConfig(min_splats=500))
    counts = [s.count] + [lv.count for lv in levels]
    assert len(levels) >= 2
    assert all(b * 2 <= a for a, b in zip(counts, counts[1:]))
    assert sum(counts[1:]) < 0.3 * s.count
    assert build_levels(random_splats(100), LodConfig()) == []
    with pytest.raises(ValueError, match="max_children"):
        LodConfig(max_children=1)


def test_bundle_lists_levels_and_old_bundles_still_validate(tmp_path):
    s = random_splats(6000, seed=4, sh=0)
    manifest = write_layer_bundle(tmp_path, "lod-scene", "", {}, [("room", s, (1.0, 3.0))], lod=LodConfig(min_splats=1000))
    assert manifest["format_version"] == 2
    lod = manifest["layers"][0]["lod"]
    assert lod["levels"][0]["file"] == "layers/layer-0.lod1.spz"
    for level in lod["levels"]:
        assert read_splats(tmp_path / level["file"]).count == level["splat_count"]
    assert read_manifest(tmp_path / "scene.json") == manifest
    plain = write_layer_bundle(tmp_path / "plain", "plain", "", {}, [("room", s, (1.0, 3.0))], lod=None)
    assert "lod" not in plain["layers"][0]
    old = copy.deepcopy(plain)
    old["format_version"] = 1
    validate_manifest(old)  # a version 1 bundle still opens
    bad = copy.deepcopy(manifest)
    bad["format_version"] = 1
    with pytest.raises(BundleFormatError, match=r"layers\[0\]\.lod"):
        validate_manifest(bad)
    bad = copy.deepcopy(manifest)
    bad["layers"][0]["lod"]["levels"][0]["splat_count"] = s.count
    with pytest.raises(BundleFormatError, match=r"layers\[0\]\.lod\.levels\[0\]\.splat_count"):
        validate_manifest(bad)
    bad = copy.deepcopy(manifest)
    bad["layers"][0]["lod"]["levels"][0]["file"] = "layers/layer-0.spz"
    with pytest.raises(BundleFormatError, match=r"layers\[0\]\.lod\.levels\[0\]\.file"):
        validate_manifest(bad)
    bad = copy.deepcopy(manifest)
    del bad["layers"][0]["lod"]["levels"][0]["splat_size"]
    with pytest.raises(BundleFormatError, match=r"layers\[0\]\.lod\.levels\[0\]"):
        validate_manifest(bad)


def test_objects_get_levels_in_their_own_frame(tmp_path):
    layer = random_splats(200, seed=5, sh=0)
    thing = random_splats(3000, seed=6, sh=3)
    obj = {"id": "obj-thing", "label": "thing", "layer": "layer-0", "splats": thing,
           "transform": {"translation": [1.0, 0.0, -2.0], "rotation": [0.0, 0.0, 0.0, 1.0], "scale": 2.0}, "support_plane": None}
    manifest = write_layer_bundle(tmp_path, "with-object", "", {}, [("room", layer, (1.0, 3.0))], objects=[obj], lod=LodConfig(min_splats=1000))
    assert "lod" not in manifest["layers"][0]  # under min_splats
    lod = manifest["objects"][0]["lod"]
    level = read_splats(tmp_path / lod["levels"][0]["file"])
    assert level.sh.shape[1] == 3  # SH kept (degree 1)
    # the object frame: the levels' means stay inside the object's local bounds, not moved by its transform
    assert np.all(level.positions.min(0) >= thing.positions.min(0) - 1e-3) and np.all(level.positions.max(0) <= thing.positions.max(0) + 1e-3)
    assert lod["levels"][0]["splat_size"] > lod["splat_size"]
