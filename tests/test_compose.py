"""Recomposition: planes found by RANSAC, objects snapped onto them and kept out of walls, contact
shadows that follow a moved object (pixel test with the reference rasteriser), undo restoring
identical files, bad edits changing nothing."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from strata.bundle.io import read_splats
from strata.bundle.manifest import read_manifest
from strata.bundle.scene_bundle import write_layer_bundle
from strata.bundle.splats import Splats
from strata.ops.planes import Plane, PlaneFitConfig, fit_planes
from strata.ops.rasterize_reference import rasterize
from strata.ops.shadows import ShadowConfig, contact_shadow
from strata.pipeline.compose import (EditError, compose, parse_edit, rebake_shadows, shadow_file,
                                     shadow_splats, write_revision, _box_corners, _matrix)

FLOOR_Y = -1.6
ROOM = (-3.0, 3.0, -4.0, 2.5)  # x0, x1, z0, z1
CEILING_Y = 1.0


def room_points(step: float = 0.05, seed: int = 0) -> np.ndarray:
    """A box room's surfaces as points, with 5 mm noise."""
    x0, x1, z0, z1 = ROOM
    xs, zs, ys = np.arange(x0, x1, step), np.arange(z0, z1, step), np.arange(FLOOR_Y, CEILING_Y, step)
    gx, gz = np.meshgrid(xs, zs)
    floor = np.stack([gx.ravel(), np.full(gx.size, FLOOR_Y), gz.ravel()], 1)
    ceiling = floor.copy()
    ceiling[:, 1] = CEILING_Y
    walls = []
    for x in (x0, x1):
        a, b = np.meshgrid(ys, zs)
        walls.append(np.stack([np.full(a.size, x), a.ravel(), b.ravel()], 1))
    for z in (z0, z1):
        a, b = np.meshgrid(xs, ys)
        walls.append(np.stack([a.ravel(), b.ravel(), np.full(a.size, z)], 1))
    pts = np.concatenate([floor, ceiling, *walls])
    return pts + np.random.default_rng(seed).normal(scale=0.005, size=pts.shape)


def floor_splats(step: float = 0.05) -> Splats:
    x0, x1, z0, z1 = ROOM
    gx, gz = np.meshgrid(np.arange(x0, x1, step), np.arange(z0, z1, step))
    n = gx.size
    pos = np.stack([gx.ravel(), np.full(n, FLOOR_Y), gz.ravel()], 1)
    q = np.tile([math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)], (n, 1))  # z axis turned onto +y: flat on the floor
    return Splats(pos, np.tile([0.6 * step, 0.6 * step, 0.002], (n, 1)), q, np.full((n, 3), 0.8), np.full(n, 0.99))


def box_object(seed: int = 1) -> Splats:
    """A 0.8 x 0.5 x 0.6 m box's surface in its local frame (base centre at the origin)."""
    rng = np.random.default_rng(seed)
    half = np.array([0.4, 0.25, 0.3])
    p = rng.uniform(-1, 1, (3000, 3))
    axis = rng.integers(0, 3, 3000)
    p[np.arange(3000), axis] = np.sign(p[np.arange(3000), axis])
    p = p * half + [0.0, half[1], 0.0]
    return Splats(p, np.full((3000, 3), 0.02), np.tile([0.0, 0.0, 0.0, 1.0], (3000, 1)), rng.uniform(0.2, 0.6, (3000, 3)),
                  np.full(3000, 0.99))


@pytest.fixture(scope="module")
def planes() -> list[Plane]:
    return fit_planes(room_points(), PlaneFitConfig(distance=0.02))


def make_room(folder: Path, planes: list[Plane], at=(0.0, -1.5)) -> dict:
    local = box_object()
    floor = next(p for p in planes if p.kind == "floor")
    entry = {"id": "obj-box", "label": "box", "layer": "layer-0", "file": "objects/obj-box.spz", "splat_count": local.count,
             "transform": {"translation": [at[0], FLOOR_Y, at[1]], "rotation": [0.0, 0.0, 0.0, 1.0], "scale": 1.0},
             "support_plane": floor.support_json()}
    obj = {**entry, "splats": local, "shadow": (shadow_file(entry, ShadowConfig()), shadow_splats(local, entry, ShadowConfig()))}
    return write_layer_bundle(folder, "room", "a box in a room", {}, [("background", floor_splats(), (0.5, 6.0))],
                              objects=[obj], planes=[p.to_json() for p in planes])


def test_ransac_finds_the_floor_ceiling_and_four_walls(planes) -> None:
    kinds = sorted(p.kind for p in planes)
    assert kinds == ["ceiling", "floor", "wall", "wall", "wall", "wall"], kinds
    floor = next(p for p in planes if p.kind == "floor")
    assert floor.normal[1] > 0.999 and abs(floor.height_at(0.0, 0.0) - FLOOR_Y) < 0.01
    x0, x1, z0, z1 = ROOM
    for plane in planes:
        if plane.kind == "wall":
            assert plane.offset < 0, "normals point into the room (towards the capture point)"
            expected = {(1, 0): -x0, (-1, 0): x1, (0, 1): -z0, (0, -1): z1}[(int(round(plane.normal[0])), int(round(plane.normal[2])))]
            assert abs(-plane.offset - expected) < 0.01


def test_a_table_top_is_named_a_table(planes) -> None:
    gx, gz = np.meshgrid(np.arange(-0.5, 0.5, 0.02), np.arange(-2.0, -1.2, 0.02))
    table = np.stack([gx.ravel(), np.full(gx.size, FLOOR_Y + 0.74), gz.ravel()], 1)
    found = fit_planes(np.concatenate([room_points(), table]), PlaneFitConfig(distance=0.02, min_share=0.01))
    tables = [p for p in found if p.kind == "table"]
    assert len(tables) == 1 and abs(tables[0].height_at(0.0, -1.6) - (FLOOR_Y + 0.74)) < 0.01


def test_snapping_keeps_the_object_on_the_floor_for_random_moves(tmp_path: Path, planes) -> None:
    base = make_room(tmp_path, planes)
    floor = next(p for p in planes if p.kind == "floor")
    rng = np.random.default_rng(3)
    for k in range(40):
        target = [float(rng.uniform(-4, 4)), float(FLOOR_Y + rng.uniform(-0.5, 0.04)), float(rng.uniform(-5, 3.5))]
        yaw = rng.uniform(-np.pi, np.pi)
        tilt = rng.normal(scale=0.2, size=2)  # a sloppy client: slightly tipped over
        from scipy.spatial.transform import Rotation
        q = Rotation.from_euler("xyz", [tilt[0], yaw, tilt[1]]).as_quat().tolist()
        edit = parse_edit({"object": "obj-box", "transform": {"translation": target, "rotation": q}}, base)
        placed = compose(base, [edit], 2).manifest["objects"][0]
        t = np.asarray(placed["transform"]["translation"])
        assert abs(t[1] - floor.height_at(t[0], t[2])) < 1e-5, "the base rests on the floor"
        up = _matrix(placed["transform"]["rotation"]) @ [0.0, 1.0, 0.0]
        assert up @ floor.normal > 1 - 1e-9, "upright on it"
        corners = _box_corners(placed["local_aabb"]) @ _matrix(placed["transform"]["rotation"]).T + t
        x0, x1, z0, z1 = ROOM
        assert corners[:, 0].min() >= x0 - 0.02 and corners[:, 0].max() <= x1 + 0.02, k
        assert corners[:, 2].min() >= z0 - 0.02 and corners[:, 2].max() <= z1 + 0.02, k


def test_a_move_into_a_wall_is_clamped_with_the_reason(tmp_path: Path, planes) -> None:
    base = make_room(tmp_path, planes)
    edit = parse_edit({"object": "obj-box", "transform": {"translation": [2.9, FLOOR_Y, -1.5]}}, base)
    result = compose(base, [edit], 2).results[0]
    assert result.clamped is not None and "wall" in result.clamped and "pushed back" in result.clamped
    assert result.transform["translation"][0] <= ROOM[1] - 0.4 + 0.02  # the box's half width stays inside
    free = parse_edit({"object": "obj-box", "transform": {"translation": [1.0, FLOOR_Y, -1.0]}}, base)
    assert compose(base, [free], 2).results[0].clamped is None


def test_dropping_onto_a_table_and_off_it(tmp_path: Path) -> None:
    gx, gz = np.meshgrid(np.arange(-0.5, 0.5, 0.02), np.arange(-2.0, -1.2, 0.02))
    table = np.stack([gx.ravel(), np.full(gx.size, FLOOR_Y + 0.74), gz.ravel()], 1)
    planes = fit_planes(np.concatenate([room_points(), table]), PlaneFitConfig(distance=0.02, min_share=0.01))
    base = make_room(tmp_path, planes, at=(2.0, 0.0))
    above = compose(base, [parse_edit({"object": "obj-box", "transform": {"translation": [0.0, 0.0, -1.6]}}, base)], 2)
    assert abs(above.manifest["objects"][0]["transform"]["translation"][1] - (FLOOR_Y + 0.74)) < 0.01
    assert above.manifest["objects"][0]["support_plane"]["kind"] == "table"
    along_floor = compose(base, [parse_edit({"object": "obj-box", "transform": {"translation": [0.0, FLOOR_Y, -1.6]}}, base)], 2)
    assert abs(along_floor.manifest["objects"][0]["transform"]["translation"][1] - FLOOR_Y) < 0.01, "slid under the table"


def _shadow_view(folder: Path, manifest: dict) -> np.ndarray:
    """Top-down view of the floor and the shadows only (the object itself would hide its shadow)."""
    parts = [read_splats(folder / manifest["layers"][0]["file"])]
    parts += [read_splats(folder / o["shadow"]["file"]) for o in manifest["objects"] if o.get("shadow")]
    cat = {k: np.concatenate([getattr(p, k) for p in parts]) for k in ("positions", "scales", "rotations", "colors", "alphas")}
    down = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # camera looks down -Y, its up is -Z
    out = rasterize(cat["positions"], cat["scales"], cat["rotations"], cat["colors"], cat["alphas"], None, down,
                    np.array([0.0, 2.0, -1.0]), 90.0, 96, 96)
    return out.rgb.mean(axis=2)


def _spot(img: np.ndarray, x: float, z: float, r: int = 3) -> float:
    # pinhole at (0, 2, -1) looking down, focal = 48 px at 3.6 m height above the floor
    focal, height = 48.0, 2.0 - FLOOR_Y
    u, v = 48 + focal * x / height, 48 + focal * (z + 1.0) / height
    return float(img[int(v) - r:int(v) + r + 1, int(u) - r:int(u) + r + 1].mean())


def test_the_shadow_follows_the_moved_object(tmp_path: Path, planes) -> None:
    base = make_room(tmp_path, planes, at=(-1.0, -1.5))
    before = _shadow_view(tmp_path, base)
    empty_floor = _spot(before, 1.0, -0.5)
    assert _spot(before, -1.0, -1.5) < 0.75 * empty_floor, "a shadow under the object"
    edit = parse_edit({"object": "obj-box", "transform": {"translation": [1.0, FLOOR_Y, -0.5]}}, base)
    composition = compose(base, [edit], 2)
    writes = rebake_shadows(composition.manifest, tmp_path)
    assert list(writes) == [composition.manifest["objects"][0]["shadow"]["file"]], "only the moved object's shadow is new"
    write_revision(tmp_path, composition.manifest, writes)
    after = _shadow_view(tmp_path, read_manifest(tmp_path / "scene.json"))
    assert _spot(after, 1.0, -0.5) < 0.75 * empty_floor, "the shadow is under the new place"
    assert _spot(after, -1.0, -1.5) > 0.97 * empty_floor, "and gone from the old one"


def test_undo_restores_identical_files(tmp_path: Path, planes) -> None:
    base = make_room(tmp_path, planes)
    (tmp_path / "scene.base.json").write_bytes((tmp_path / "scene.json").read_bytes())
    files_before = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*.spz")}
    edit = parse_edit({"object": "obj-box", "transform": {"translation": [1.5, FLOOR_Y, 0.5], "scale": 1.3}}, base)
    for revision, edits in ((2, [edit]), (3, [])):
        composition = compose(base, edits, revision)
        write_revision(tmp_path, composition.manifest, rebake_shadows(composition.manifest, tmp_path))
    restored = read_manifest(tmp_path / "scene.json")
    assert {**restored, "revision": 1} == base
    for name in [o["file"] for o in restored["objects"]] + [o["shadow"]["file"] for o in restored["objects"]] + \
            [layer["file"] for layer in restored["layers"]]:
        assert (tmp_path / name).read_bytes() == files_before[Path(name)], name


@pytest.mark.parametrize("raw,field", [
    ({"object": "obj-nope", "transform": {"scale": 2.0}}, "object"),
    ({"object": "obj-box", "transform": {"translation": [float("nan"), 0.0, 0.0]}}, "transform.translation[0]"),
    ({"object": "obj-box", "transform": {"translation": [0.0, float("inf"), 0.0]}}, "transform.translation[1]"),
    ({"object": "obj-box", "transform": {"scale": 0.0}}, "transform.scale"),
    ({"object": "obj-box", "transform": {"scale": -1.0}}, "transform.scale"),
    ({"object": "obj-box", "transform": {"rotation": [0.0, 0.0, 0.0, 0.0]}}, "transform.rotation"),
])
def test_bad_edits_are_rejected_naming_the_field(tmp_path: Path, planes, raw, field) -> None:
    base = make_room(tmp_path, planes)
    with pytest.raises(EditError) as err:
        parse_edit(raw, base)
    assert err.value.field == field


def test_shadow_grid_blur_matches_a_direct_gaussian_filter() -> None:
    """The shadow's cv2 blur (the fast path) against scipy's Gaussian filter of the same occupancy."""
    rng = np.random.default_rng(0)
    pts = np.concatenate([rng.uniform([-0.4, FLOOR_Y, -0.3], [0.4, FLOOR_Y + 0.8, 0.3], (4000, 3))])
    config = ShadowConfig(gain=1.0, max_opacity=0.9, min_opacity=0.0)
    s = contact_shadow(pts, np.array([0.0, 1.0, 0.0]), FLOOR_Y, config)
    # the reference: the module docstring's formula, cell by cell
    cell = config.cell
    u, v = pts[:, 0], -pts[:, 2]  # the plane basis for normal +Y is (x, -z) (rotation_between z -> y)
    occ_val = np.exp(-np.maximum(pts[:, 1] - FLOOR_Y, 0) / config.falloff)
    cu = np.floor((s.positions[:, 0]) / cell).astype(int)
    cv_ = np.floor((-s.positions[:, 2]) / cell).astype(int)
    lo = np.array([cu.min(), cv_.min()]) - 20
    grid = np.zeros((cv_.max() - lo[1] + 21, cu.max() - lo[0] + 21))
    np.maximum.at(grid, (np.floor(v / cell).astype(int) - lo[1], np.floor(u / cell).astype(int) - lo[0]), occ_val)
    ref = config.max_opacity * np.minimum(1, config.gain * gaussian_filter(grid, config.blur / cell, mode="constant", truncate=4.0))
    got = ref[cv_ - lo[1], cu - lo[0]]
    assert np.abs(got - s.alphas).max() < 0.01
    assert s.alphas.max() > 0.5 and np.allclose(s.positions[:, 1], FLOOR_Y + config.lift, atol=1e-5)


def test_layer_and_hide_edits_need_no_snapping(tmp_path: Path, planes) -> None:
    base = make_room(tmp_path, planes)
    composition = compose(base, [parse_edit({"object": "obj-box", "visible": False}, base),
                                 parse_edit({"layer": "layer-0", "visible": False}, base)], 2)
    assert composition.manifest["objects"][0]["transform"] == base["objects"][0]["transform"]
    assert composition.manifest["objects"][0]["visible"] is False and composition.manifest["layers"][0]["visible"] is False
    assert rebake_shadows(composition.manifest, tmp_path) == {}, "a hidden object's shadow is not rebuilt"


def test_strata_edit_moves_snaps_and_undoes_a_scene_folder(tmp_path: Path, planes, capsys) -> None:
    from strata.cli import main

    base = make_room(tmp_path, planes)
    original = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    for bad in (["--move", "obj-nope", "1", "0", "0"], ["--scale", "obj-box", "0"], ["--scale", "obj-box", "-1"],
                ["--move", "obj-box", "nan", "0", "0"], ["--move", "obj-box", "x", "0", "0"], ["--undo"]):
        assert main(["edit", str(tmp_path), *bad]) == 2, bad
        assert "error" in capsys.readouterr().err
        assert (tmp_path / "scene.json").read_bytes() == original[Path("scene.json")], bad
        assert not (tmp_path / "edits.json").exists(), "a refused edit writes no log"
    assert main(["edit", str(tmp_path), "--move", "obj-box", "1", "0.5", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["revision"] == 2 and out["result"]["support"] is not None
    assert out["result"]["transform"]["translation"] == pytest.approx([1.0, FLOOR_Y, -1.5], abs=0.01), "dropped back onto the floor"
    moved = read_manifest(tmp_path / "scene.json")
    assert moved["objects"][0]["shadow"]["file"] != base["objects"][0]["shadow"]["file"]
    assert main(["edit", str(tmp_path), "--move", "obj-box", "5", "0", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "wall" in out["result"]["clamped"]
    assert main(["edit", str(tmp_path), "--undo"]) == 0 and main(["edit", str(tmp_path), "--undo"]) == 0
    restored = read_manifest(tmp_path / "scene.json")
    assert restored["revision"] == 5 and {**restored, "revision": 1} == base
    for name, data in original.items():
        if name.suffix == ".spz":
            assert (tmp_path / name).read_bytes() == data, name
    log = json.loads((tmp_path / "edits.json").read_text())
    assert [("undo" if r.get("undo") else "edit") for r in log["records"]] == ["edit", "edit", "undo", "undo"]


def test_a_move_below_the_floor_comes_back_up_without_a_clamp(tmp_path: Path, planes) -> None:
    base = make_room(tmp_path, planes)
    edit = parse_edit({"object": "obj-box", "transform": {"translation": [0.5, FLOOR_Y - 0.8, -1.0]}}, base)
    result = compose(base, [edit], 2).results[0]
    assert result.clamped is None and abs(result.transform["translation"][1] - FLOOR_Y) < 0.01
    off = parse_edit({"object": "obj-box", "transform": {"translation": [0.5, FLOOR_Y, -9.0]}}, base)
    result = compose(base, [off], 2).results[0]
    assert "no surface under" in result.clamped and result.transform["translation"][2] > ROOM[2] - 0.01
