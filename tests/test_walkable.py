"""The walkable region: inside a ray-cast room's walls, off the furniture, through scene.json and back."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from manifest_example import example_manifest
from PIL import Image

from strata.backends.procedural.render import Camera, pack_scene, render
from strata.bundle import BundleFormatError, read_manifest, validate_manifest, write_manifest
from strata.eval.harness import EvalConfig, evaluate_folder, make_views, walk_positions
from strata.eval.report import format_table
from strata.pipeline.build import BuildConfig, build_scene
from strata.pipeline.compose import Edit, compose, write_revision
from strata.bundle.walkable import pack_cells, region_from_json, region_to_json, unpack_cells
from strata.ops.depth_prior import GROUND, SKY, VERTICAL, PriorParams
from strata.ops.erp import erp_pixel_directions
from strata.ops.walkable import WalkableConfig, walkable_region
from strata.pipeline.depth import DepthConfig, estimate_depth
from strata.pipeline.panorama import PanoramaConfig, generate_panorama


@pytest.fixture(scope="module")
def room():
    result = generate_panorama("a living room with a sofa, a table and a plant", 3, PanoramaConfig(width=512, supersample=1))
    desc = result.description
    depth = estimate_depth(result.rgb, DepthConfig(backend="oracle", prior=PriorParams(camera_height=desc.camera_height)),
                           result.ground_truth.depth)
    region = walkable_region(depth.depth, depth.depth, depth.classes, desc.camera_height, depth.indoor)
    return desc, region


def _cell_centres(region) -> tuple[np.ndarray, np.ndarray]:
    j, i = np.nonzero(region.cells)
    return region.origin[0] + (i + 0.5) * region.cell, region.origin[1] + (j + 0.5) * region.cell


def test_the_region_holds_the_camera_and_most_of_the_floor(room) -> None:
    desc, region = room
    assert region.contains(np.array(0.0), np.array(0.0)), "the capture point is walkable"
    assert region.area_m2 > 8.0, "most of the seen floor is walkable"
    assert region.plane_y == pytest.approx(-desc.camera_height) and region.note is None


def test_the_region_lies_inside_the_walls_and_off_the_furniture(room) -> None:
    """Ray-cast from walkable cells (ground truth): floor right below, the ceiling (not an object) above, and
    nothing within the body radius (less half a cell of quantisation) around at any height a body occupies."""
    desc, region = room
    arrays = pack_scene(desc)
    x, z = _cell_centres(region)
    pick = np.random.default_rng(0).choice(len(x), size=min(120, len(x)), replace=False)
    floor_y = -desc.camera_height
    for k in pick:
        for above in (0.3, 1.0):
            r = render(arrays, Camera((float(x[k]), floor_y + above, float(z[k]))), 32, 16, erp=True, supersample=1).depth
            assert abs(float(r[-1].min()) - above) < 0.05, f"no floor under the walkable cell ({x[k]:.2f}, {z[k]:.2f})"
            assert float(r[0].min()) > desc.camera_height + 0.2 - above - 0.05, f"something overhead at ({x[k]:.2f}, {z[k]:.2f})"
            side = r[5:11].min()  # rays within ~30 degrees of level
            assert side > WalkableConfig().body_radius - region.cell, f"a surface {side:.2f} m from ({x[k]:.2f}, {z[k]:.2f})"


def test_the_region_round_trips_through_scene_json(room, tmp_path: Path) -> None:
    _, region = room
    manifest = example_manifest()
    manifest["walkable"] = region_to_json(region)
    write_manifest(tmp_path / "scene.json", manifest)
    stored = read_manifest(tmp_path / "scene.json")["walkable"]
    back = region_from_json(stored)
    assert np.array_equal(back.cells, region.cells) and back.origin == pytest.approx(region.origin)
    assert stored["area_m2"] == pytest.approx(region.area_m2, abs=1e-3) and stored["outline"]
    del manifest["walkable"]
    validate_manifest(manifest)  # bundles written before the field stay valid


def test_cells_pack_msb_first_row_major() -> None:
    cells = np.zeros((3, 5), bool)
    cells[0, 0] = cells[2, 4] = True  # bits 0 and 14
    text = pack_cells(cells)
    assert list(__import__("base64").b64decode(text)) == [0b1000_0000, 0b0000_0010]
    assert np.array_equal(unpack_cells(text, 5, 3), cells)


@pytest.mark.parametrize("path,value,field", [
    (("cells",), "AAAAAA==", "walkable.cells"),  # 4 bytes for a 5 x 4 grid
    (("size",), [5, -4], "walkable.size[1]"),
    (("plane_y",), -0.5, "walkable.plane_y"),
    (("outline",), [[[0.0, "x"]]], "walkable.outline[0][0][1]"),
])
def test_a_bad_walkable_field_is_named(path, value, field) -> None:
    manifest = example_manifest()
    manifest["walkable"] = copy.deepcopy(manifest["walkable"])
    manifest["walkable"][path[0]] = value
    with pytest.raises(BundleFormatError) as err:
        validate_manifest(manifest)
    assert err.value.field == field, str(err.value)


def test_no_floor_gives_an_almost_empty_valid_region_with_a_note() -> None:
    h, w = 64, 128
    sky = walkable_region(np.full((h, w), 1500.0, np.float32), np.full((h, w), 1500.0, np.float32),
                          np.full((h, w), SKY, np.uint8), 1.6, False)
    assert sky.note and "almost nothing" in sky.note
    assert sky.contains(np.array(0.0), np.array(0.0)) and sky.area_m2 < 0.5
    manifest = example_manifest()
    manifest["walkable"] = region_to_json(sky)
    validate_manifest(manifest)
    # a camera boxed in by a wall 0.4 m away on every side: the camera's cell only
    dirs = erp_pixel_directions(w, h)
    box = (0.4 / np.maximum(np.abs(dirs[..., 0]), np.abs(dirs[..., 2])).clip(1e-6)).clip(max=1.6 / np.abs(dirs[..., 1]).clip(1e-6))
    classes = np.where(dirs[..., 1] * box <= -1.6 + 1e-6, GROUND, VERTICAL).astype(np.uint8)
    boxed = walkable_region(box, box, classes, 1.6, True)
    assert boxed.note and boxed.contains(np.array(0.0), np.array(0.0)) and boxed.area_m2 <= 0.1


def test_deterministic_and_config_checked(room) -> None:
    with pytest.raises(ValueError, match="walkable.cell"):
        WalkableConfig(cell=0.0).validate()
    h, w = 64, 128
    dirs = erp_pixel_directions(w, h)
    floor = np.where(dirs[..., 1] < -0.05, 1.6 / np.abs(dirs[..., 1]).clip(1e-6), 8.0).astype(np.float32)
    classes = np.where(dirs[..., 1] < -0.05, GROUND, VERTICAL).astype(np.uint8)
    a = walkable_region(floor, floor, classes, 1.6, True)
    b = walkable_region(floor.copy(), floor.copy(), classes.copy(), 1.6, True)
    assert np.array_equal(a.cells, b.cells) and a.outline == b.outline and a.area_m2 > 10


def test_eval_picks_off_centre_cameras_inside_the_region(room) -> None:
    desc, region = room
    views = make_views(pack_scene(desc), EvalConfig(views_per_offset=3), walkable=region)
    off = [v for v in views if v.group != "centre"]
    assert len(off) >= 6
    for v in off:
        assert region.contains(np.array(v.camera.position[0]), np.array(v.camera.position[2]))
    for offset in (0.5, 1.0):
        points = walk_positions(region, offset, 4)
        assert len(points) == 4 and all(region.contains(np.array(p[0]), np.array(p[2])) for p in points)
        assert all(abs(np.hypot(p[0], p[2]) - offset) < 1e-9 and p[1] == 0.0 for p in points)


def test_the_build_writes_it_and_the_eval_scores_it(tmp_path: Path) -> None:
    """A user panorama (no ground truth) through the whole build: scene.json carries the region, the
    eval reports the off-centre holes inside it, the report's table shows them."""
    result = generate_panorama("a bedroom with a bed and a wardrobe", 5, PanoramaConfig(width=256, supersample=1))
    folder = tmp_path / "scene"
    folder.mkdir()
    Image.fromarray(result.rgb).save(folder / "panorama.png")  # no ground_truth/: scored as a user panorama
    build_scene(folder, result.rgb, "scene", "bedroom", {}, dataclasses.replace(BuildConfig(), check="off"))
    walkable = read_manifest(folder / "scene.json")["walkable"]
    assert walkable["source"] == "estimated" and walkable["area_m2"] > 0 and walkable["outline"]
    report = evaluate_folder(folder, EvalConfig(walk_positions=2, walk_view_size=48), sheet=False)
    walk = report["walkable"]
    assert walk["area_m2"] == walkable["area_m2"] and walk["positions"] >= 1
    assert all(v is None or 0.0 <= v <= 1.0 for v in walk["offcentre_holes"].values())
    assert "walkable region" in format_table(report)


def test_edits_carry_the_region_unchanged(tmp_path: Path) -> None:
    """v1: moving an object does not change the background's walkable region; every revision keeps it."""
    base = example_manifest()
    obj = base["objects"][0]
    moved = [obj["transform"]["translation"][0] + 0.5, obj["transform"]["translation"][1], obj["transform"]["translation"][2]]
    edits = [Edit("object", obj["id"], translation=tuple(moved)), Edit("layer", base["layers"][1]["id"], visible=False)]
    composition = compose(base, edits, base["revision"] + 1)
    assert composition.manifest["walkable"] == base["walkable"]
    write_revision(tmp_path, composition.manifest, {})
    assert read_manifest(tmp_path / "scene.json")["walkable"] == base["walkable"]


def test_the_shared_example_decodes_as_the_viewer_decodes_it() -> None:
    """examples/scene.json's walkable is the shared vector: web/src/camera/walk.test.ts expects the same bits."""
    cells = region_from_json(example_manifest()["walkable"]).cells
    assert "".join("1" if b else "0" for b in cells.ravel()) == "01110111111111101110"


def test_the_build_takes_the_depth_stages_camera_height_when_it_has_one() -> None:
    from types import SimpleNamespace

    from strata.pipeline.walkable import camera_height_of

    config = DepthConfig(prior=PriorParams(camera_height=1.3))
    assert camera_height_of(SimpleNamespace(depth_result=SimpleNamespace(camera_height=1.75)), config) == 1.75
    assert camera_height_of(SimpleNamespace(depth_result=SimpleNamespace()), config) == 1.3  # a DepthResult without one


def test_floor_grown_up_a_wall_of_its_colour_counts_only_as_far_as_seen_either_side():
    """A round room 2 m across the camera, but for a quarter of the azimuth the floor region ran up a wall of its
    colour to the horizon and the ceiling ran down to 2 degrees (the bathroom photo): the layout put that
    wall at 10 m, so the depth sees floor out to 10 m there. Nothing seen ends that floor, so it counts
    only as far as the floor ends in the columns either side; elsewhere the region reaches the walls."""
    from strata.ops.depth_prior import CEILING, WALL

    w, h, cam_h, ceil_y = 720, 360, 1.6, 1.1
    dirs = erp_pixel_directions(w, h)
    horiz = np.hypot(dirs[..., 0], dirs[..., 2])
    lon = np.arctan2(dirs[0, :, 0], -dirs[0, :, 2])
    misread = (lon > np.radians(45)) & (lon < np.radians(135))  # round +x
    wall_r = np.where(misread, 10.0, 2.0)[None, :]
    floor_t = np.where(dirs[..., 1] < 0, cam_h / np.maximum(-dirs[..., 1], 1e-9), np.inf)
    ceil_t = np.where(dirs[..., 1] > 0, ceil_y / np.maximum(dirs[..., 1], 1e-9), np.inf)
    depth = np.minimum(np.minimum(floor_t, ceil_t), wall_r / horiz).astype(np.float32)
    lat = np.arcsin(dirs[..., 1])
    classes = np.where(floor_t <= depth + 1e-6, GROUND, np.where(ceil_t <= depth + 1e-6, CEILING, WALL)).astype(np.uint8)
    classes[:, misread] = np.where(lat[:, misread] < 0, GROUND, np.where(lat[:, misread] > np.radians(2.0), CEILING, WALL))
    region = walkable_region(depth, depth, classes, cam_h, True)
    x, z = _cell_centres(region)
    toward = np.abs(np.arctan2(x, -z) - np.pi / 2) < np.radians(30)
    assert toward.any() and np.hypot(x, z)[toward].max() < 2.0, "the floor counts no farther than the walls either side"
    assert np.hypot(x, z)[~toward].max() > 1.6, "the rest of the room is walkable to its walls"
    assert region.note and "nothing seen ends the floor" in region.note
