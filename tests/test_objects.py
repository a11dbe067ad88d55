"""Object extraction on a small procedural room (ground-truth depth and instances, so the test measures
this stage, not the depth estimate): the sofa and the armchair become objects near their true
positions, resting on the floor (a contact shadow once moved), cut out of their layer; the rug stays."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from strata.bundle.io import read_splats
from strata.bundle.manifest import read_manifest
from strata.eval.layered import oracle_for
from strata.pipeline.build import layers_instances
from strata.pipeline.depth import DepthConfig
from strata.pipeline.layered import LayeredConfig, build_layered_panorama
from strata.pipeline.lift import lift_layers
from strata.pipeline.object_completion import COMPLETIONS, FrontSurface
from strata.pipeline.objects import ObjectConfig, ObjectError, closed_share, extract_objects, group_fragments
from strata.pipeline.scene_writer import write_scene_bundle
from strata.pipeline.panorama import PanoramaConfig, generate_panorama, read_ground_truth, write_panorama
from strata.pipeline.segment import SegmentConfig
from strata.bundle.splats import Splats

PROMPT, SEED, WIDTH = "a cozy living room with a sofa and a lamp", 2, 384


@pytest.fixture(scope="module")
def room(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("objects") / "living"
    config = PanoramaConfig(width=WIDTH)
    write_panorama(folder, generate_panorama(PROMPT, SEED, config), config)
    from PIL import Image
    rgb = np.asarray(Image.open(folder / "panorama.png").convert("RGB"))
    config = LayeredConfig(depth=dataclasses.replace(DepthConfig(), backend="oracle"), segment=SegmentConfig(backend="oracle"))
    layered = build_layered_panorama(rgb, config, oracle_for(folder, {"depth", "segment"}))
    # build_scene's stages from the layered panorama on (its Gaussian fitting left out: this tests the objects)
    extraction = extract_objects(layered.rgb, layered.depth, layered.own, layered.segmentation.ids, layers_instances(layered),
                                 layered.depth_result.depth, ObjectConfig(group_tolerance=0.0), layered.depth_result.indoor)
    lifted = lift_layers(layered.rgb, layered.depth, extraction.own)
    write_scene_bundle(folder, "living", PROMPT, {}, lifted, extraction)
    return folder


def test_the_sofa_like_objects_are_found_near_their_true_place(room: Path) -> None:
    manifest = read_manifest(room / "scene.json")
    desc, _, _ = read_ground_truth(room)
    found = {o["id"]: o for o in manifest["objects"]}
    # the prompt asks for a sofa; the generator adds its own extras (armchair, rug) per seed
    checked = 0
    for gt in (o for o in desc.objects if o.kind in ("sofa", "armchair")):
        obj = found.get(f"obj-{gt.id}")
        assert obj is not None, f"the {gt.kind} is not an object: {sorted(found)}"
        error = np.linalg.norm(np.asarray(obj["transform"]["translation"]) - np.asarray(gt.position))
        assert error < 0.25, f"{gt.kind}: {error:.2f} m from its true base centre"
        checked += 1
    assert checked >= 1, "the sofa the prompt asked for is in the scene"
    for rug in (o for o in desc.objects if o.kind == "rug"):
        assert f"obj-{rug.id}" not in found, "a rug is flush with the floor (no closed depth region): it stays in its layer"


def test_objects_rest_on_the_floor_plane_and_get_a_shadow_when_moved(room: Path, tmp_path: Path) -> None:
    """At revision 1 no contact shadow is added (the panorama already holds the real one: an added one would
    darken the capture view); the first move gives the object its shadow on its plane."""
    import shutil

    from strata.pipeline.compose import edit_folder

    folder = tmp_path / "room"
    shutil.copytree(room, folder)
    manifest = read_manifest(folder / "scene.json")
    assert all(o["shadow"] is None for o in manifest["objects"]), "no shadow added at revision 1"
    for obj in manifest["objects"]:
        t = obj["transform"]["translation"]
        edit_folder(folder, {"object": obj["id"], "transform": {"translation": [t[0] + 0.3, t[1], t[2]]}})
    room = folder
    manifest = read_manifest(folder / "scene.json")
    floors = [p for p in manifest["planes"] if p["kind"] == "floor"]
    camera_height = read_ground_truth(room)[0].camera_height
    assert len(floors) == 1 and abs(floors[0]["offset"] / floors[0]["normal"][1] + camera_height) < 0.02
    resting = [o for o in manifest["objects"] if o["support_plane"] is not None]
    assert len(resting) >= 2
    for obj in resting:
        n, offset = np.asarray(obj["support_plane"]["normal"]), obj["support_plane"]["offset"]
        assert abs(n @ obj["transform"]["translation"] - offset) < 1e-4, obj["id"]
        shadow = read_splats(room / obj["shadow"]["file"])
        assert shadow.count == obj["shadow"]["splat_count"] > 0
        assert np.abs(shadow.positions @ n - offset).max() < 0.01, "the shadow lies on the plane"
        local = read_splats(room / obj["file"])
        assert local.positions[:, 1].min() > -0.1, "local frame: origin at the base, +Y up"


def test_an_object_is_cut_out_of_its_layer(room: Path) -> None:
    """The sofa's layer keeps none of its Gaussians (what stays behind it is the lower layers' completed
    background, whose depth the align stage filled in)."""
    manifest = read_manifest(room / "scene.json")
    desc, _, _ = read_ground_truth(room)
    sofa = next(o for o in desc.objects if o.kind == "sofa")
    obj = next(o for o in manifest["objects"] if o["id"] == f"obj-{sofa.id}")
    layer = next(layer for layer in manifest["layers"] if layer["id"] == obj["layer"])
    assert layer["order"] > 0
    p = read_splats(room / layer["file"]).positions
    near = np.linalg.norm(p[:, [0, 2]] - np.asarray(sofa.position)[[0, 2]], axis=1) < 1.2
    near &= p[:, 1] > -desc.camera_height + 0.1  # above the rug, which shares the layer and stays in it
    assert near.sum() < 0.02 * obj["splat_count"], f"{near.sum()} of the sofa's layer's Gaussians are still where it stood"


def test_completion_backends() -> None:
    rng = np.random.default_rng(0)
    # a box 0.8 wide, 0.5 high, 0.6 deep, 3 m down -Z, seen face-on from eye height: its front face and its top
    n_front, n_top = 1500, 1500
    front_pts = np.stack([rng.uniform(-0.4, 0.4, n_front), rng.uniform(-1.6, -1.1, n_front), np.full(n_front, -2.7)], 1)
    top_pts = np.stack([rng.uniform(-0.4, 0.4, n_top), np.full(n_top, -1.1), rng.uniform(-3.3, -2.7, n_top)], 1)
    pts = np.concatenate([front_pts, top_pts])
    n = len(pts)
    front = FrontSurface(Splats(pts, np.full((n, 3), 0.01), np.tile([0, 0, 0, 1.0], (n, 1)), np.full((n, 3), 0.5), np.full(n, 0.99)),
                         np.stack([np.zeros(n, int), np.arange(n)], 1), np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]), 256)
    whole = COMPLETIONS["mirror"].complete(front, ObjectConfig(mirror_percentile=100.0))
    back = whole.positions[n:]
    mirrored_front = back[np.abs(back[:, 1] + 1.1) > 1e-3]
    assert len(mirrored_front) >= n_front - 5 and np.abs(mirrored_front[:, 2] + 3.3).max() < 0.01, "the front face lands on the back face"
    assert np.all(whole.positions[:, 2] >= -3.3 - 0.01), "nothing behind the box"
    extruded = COMPLETIONS["extrude"].complete(front, ObjectConfig())
    assert extruded.count > n and extruded.positions[:, 2].min() < -3.0 - 0.1
    with pytest.raises(ObjectError) as err:
        COMPLETIONS["image_to_3d"].complete(front, ObjectConfig())
    assert err.value.field == "objects.completion"
    with pytest.raises(ObjectError) as err:  # and refused at validation, before any stage has run
        ObjectConfig(completion="image_to_3d").validate()
    assert err.value.field == "objects.completion" and "not bundle" in str(err.value)
    with pytest.raises(ObjectError) as err:
        ObjectConfig(completion="nerf").validate()
    assert err.value.field == "objects.completion"


def test_closed_depth_region() -> None:
    depth = np.full((32, 64), 5.0)
    mask = np.zeros((32, 64), bool)
    mask[10:20, 20:30] = True
    standing = np.where(mask, 3.0, depth)
    assert closed_share(mask, standing, 0.05) == 1.0
    assert closed_share(mask, depth, 0.05) == 0.0, "flush with its surroundings: open"


def test_an_asset_beside_the_object_does_not_open_it_when_the_outside_is_the_background() -> None:
    depth = np.full((32, 64), 3.0)  # the sofa (left) and the armchair (right) at one depth, the wall at 5 m
    sofa = np.zeros((32, 64), bool)
    sofa[10:20, 20:30] = True
    depth[:10] = depth[:, :20] = depth[:, 40:] = 5.0
    background = np.full((32, 64), 5.0)  # layer 0: the completed wall behind both
    assert closed_share(sofa, depth, 0.05) == pytest.approx(20 / 30), "the armchair's side reads as open"
    assert closed_share(sofa, depth, 0.05, background) == 1.0


def test_fragments_of_one_layer_at_one_depth_are_joined() -> None:
    h, w = 16, 48
    ids = np.zeros((h, w), np.int64)  # 0: background (a wall)
    ids[4:12, 10:16], ids[4:12, 16:22] = 1, 2  # one sofa in two superpixels
    ids[4:12, 22:26] = 3  # touching it, but a metre nearer
    ids[4:12, 26:30] = 4  # touching 3 at its depth, but in another layer
    ids[4:12, 44:], ids[4:12, :2] = 5, 6  # one object across the seam
    depth = np.full((h, w), 6.0)
    depth[4:12, 10:22] = 3.0
    depth[4:12, 22:30] = 2.0
    depth[4:12, 44:], depth[4:12, :2] = 4.0, 4.1
    rows = [{"id": 0, "background": True, "layer": 0}] + [
        {"id": i, "background": False, "layer": 2 if i == 4 else 1} for i in range(1, 7)]
    joined, kept = group_fragments(ids, depth, rows, tolerance=0.1, min_boundary=4)
    assert (joined[ids == 2] == 1).all() and (joined[ids == 6] == 5).all()
    assert (joined[ids == 3] == 3).all() and (joined[ids == 4] == 4).all() and (joined[ids == 0] == 0).all()
    assert sorted(r["id"] for r in kept) == [0, 1, 3, 4, 5]
    alone, _ = group_fragments(ids, depth, rows, tolerance=0.1, min_boundary=9)  # boundaries of 8 pixel pairs
    assert (alone == ids).all()


def test_closed_share_on_the_mask_rows_matches_the_whole_panorama() -> None:
    """extract_objects tests each candidate on its own rows (and one either side): the same answer as the full image."""
    rng = np.random.default_rng(4)
    h, w = 64, 128
    depth = rng.uniform(2.0, 6.0, (h, w))
    for k in range(20):
        mask = np.zeros((h, w), bool)
        r, c = rng.integers(0, h), rng.integers(0, w)
        rr, cc = np.ogrid[:h, :w]
        mask |= ((rr - r) ** 2 + (np.minimum(np.abs(cc - c), w - np.abs(cc - c))) ** 2) < rng.uniform(4, 200)  # wraps the seam
        near = np.where(mask, depth * rng.uniform(0.5, 1.1), depth)
        rows = np.flatnonzero(mask.any(axis=1))
        r0, r1 = max(rows[0] - 1, 0), min(rows[-1] + 2, h)
        assert closed_share(mask[r0:r1], near[r0:r1], 0.05) == closed_share(mask, near, 0.05), k


def test_a_ransac_plane_refits_to_the_same_plane_from_any_nearby_start():
    """Open3D's RANSAC runs on several threads and can return a slightly different plane from the same
    seed; refine_plane settles any nearby start on one inlier set, so builds are reproducible."""
    from strata.ops.planes import refine_plane

    rng = np.random.default_rng(3)
    floor = np.column_stack([rng.uniform(-3, 3, 4000), -1.6 + rng.normal(0, 0.004, 4000), rng.uniform(-3, 3, 4000)])
    wall = np.column_stack([rng.uniform(-3, 3, 2000), rng.uniform(-1.6, 1.0, 2000), -2.5 + rng.normal(0, 0.004, 2000)])
    points = np.concatenate([floor, wall])
    results = []
    for tilt in (0.0, 0.004, -0.006):
        start = np.array([tilt, 1.0, 0.5 * tilt])
        results.append(refine_plane(points, start / np.linalg.norm(start), -1.6 + 2 * tilt, 0.02))
    for normal, offset, inlier in results[1:]:
        assert np.array_equal(inlier, results[0][2]) and np.array_equal(normal, results[0][0]) and offset == results[0][1]
    normal, offset, inlier = results[0]
    far = np.abs(wall[:, 1] + 1.6) > 0.03
    assert inlier[:4000].mean() > 0.99 and not inlier[4000:][far].any()  # the floor's points, none of the wall's above it
    assert abs(normal[1]) > 0.9999 and offset == pytest.approx(-1.6, abs=2e-3)


def test_an_objects_smooth_surface_is_lifted_in_blocks_and_still_stands_for_exactly_its_pixels() -> None:
    """The front is lifted as the layers are (``ObjectConfig.lift``): a flat-coloured box face becomes
    blocks, far fewer Gaussians than pixels, and the asset keeps every pixel of its mask; one Gaussian a
    pixel with ``detail`` 0, as before."""
    from strata.ops.erp import erp_pixel_directions
    from strata.pipeline.lift import LiftConfig
    from strata.pipeline.object_pose import make_object

    h, w = 128, 256
    dirs = erp_pixel_directions(w, h)
    rgb = np.full((h, w, 3), 90, np.uint8)
    rgb[64:80, 120:136] = (200, 40, 40)  # a red label on the box face: its own blocks
    mask = np.zeros((h, w), bool)
    mask[56:88, 104:152] = True
    depth = np.full((h, w), 3.0) / np.abs(dirs[..., 2])  # the plane z = -3 (the box face), the view's centre at column 128
    row = {"id": 5, "label": "box", "depth_m": 3.0}
    fronts = {}
    for detail in (3.0, 0.0):
        asset = make_object(row, mask, 1, rgb, depth, dirs, [], ObjectConfig(lift=LiftConfig(detail=detail)))
        assert asset is not None and np.array_equal(asset.mask, mask)
        fronts[detail] = asset.report["front"]
    assert fronts[0.0] == mask.sum()
    assert fronts[3.0] < 0.25 * mask.sum()
