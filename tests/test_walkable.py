"""The walkable region: inside a ray-cast room's walls, off the furniture, through scene.json and back."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from manifest_example import example_manifest

from strata.backends.procedural.render import _euler
from strata.bundle import BundleFormatError, read_manifest, validate_manifest, write_manifest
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


def _inner_walls(desc) -> tuple[float, float, float, float]:
    xs, zs = [], []
    for obj in desc.objects:
        if obj.kind != "wall":
            continue
        (p,) = obj.primitives
        assert p.rotation == (0.0, 0.0, 0.0) and obj.yaw == 0.0
        if p.size[0] < 0.2:  # a wall across x: its face towards the camera
            xs.append(p.center[0] - np.sign(p.center[0]) * p.size[0])
        else:
            zs.append(p.center[2] - np.sign(p.center[2]) * p.size[2])
    return min(xs), max(xs), min(zs), max(zs)


def test_the_region_lies_inside_the_walls_and_holds_the_camera(room) -> None:
    desc, region = room
    x, z = _cell_centres(region)
    x0, x1, z0, z1 = _inner_walls(desc)
    margin = region.cell / 2  # a cell centre is at least the body radius minus half a cell from the wall
    assert x.min() > x0 + margin and x.max() < x1 - margin and z.min() > z0 + margin and z.max() < z1 - margin
    assert region.contains(np.array(0.0), np.array(0.0)), "the capture point is walkable"
    assert region.area_m2 > 0.3 * (x1 - x0) * (z1 - z0), "most of the seen floor is walkable"
    assert region.plane_y == pytest.approx(-desc.camera_height) and region.note is None


def test_the_region_keeps_off_the_furniture(room) -> None:
    desc, region = room
    checked = 0
    for obj in desc.objects:
        if obj.background or obj.support != "floor":
            continue
        yaw = _euler(0.0, obj.yaw, 0.0)
        for p in obj.primitives:
            bottom, top = (p.center[1] - p.size[1]) * obj.scale, (p.center[1] + p.size[1]) * obj.scale
            if p.shape not in ("box", "cylinder") or top < 0.3 or bottom > 1.0:
                continue  # rugs and table tops' thin legs' tips are stepped over / under
            a, b = np.meshgrid(np.linspace(-0.7, 0.7, 7), np.linspace(-0.7, 0.7, 7))
            local = np.stack([p.center[0] + a.ravel() * p.size[0], np.zeros(a.size), p.center[2] + b.ravel() * p.size[2]], 1)
            world = np.asarray(obj.position) + (local * obj.scale) @ yaw.T
            assert not region.contains(world[:, 0], world[:, 2]).any(), f"{obj.kind} footprint is walkable"
            checked += 1
    assert checked >= 3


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
