"""scene.json validation names the wrong field; writes are atomic."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from manifest_example import example_manifest

from strata.bundle import BundleFormatError, parse_manifest, read_manifest, validate_manifest, write_manifest
from strata.bundle.manifest import schema_path


def test_example_is_valid_and_round_trips(tmp_path: Path) -> None:
    m = example_manifest()
    write_manifest(tmp_path / "scene.json", m)
    assert read_manifest(tmp_path / "scene.json") == m
    assert [p.name for p in tmp_path.iterdir()] == ["scene.json"]  # no temp file left behind


def test_schema_file_is_the_shared_one() -> None:
    assert schema_path().parent.name == "shared-formats"
    assert json.loads(schema_path().read_text())["$schema"].endswith("2020-12/schema")


def mutate(path: str, value) -> dict:
    m = example_manifest()
    target = m
    keys = [int(k) if k.isdigit() else k for k in path.replace("[", ".").replace("]", "").split(".")]
    for key in keys[:-1]:
        target = target[key]
    if value is DELETE:
        del target[keys[-1]]
    else:
        target[keys[-1]] = value
    return m


DELETE = object()


@pytest.mark.parametrize("path,value,field", [
    ("format", "other", "format"),
    ("format_version", 2, "format_version"),
    ("revision", 0, "revision"),
    ("revision", 1.5, "revision"),
    ("scene_id", "../etc", "scene_id"),
    ("scene_id", "UPPER", "scene_id"),
    ("created_at", "yesterday", "created_at"),
    ("layers[0].file", "../../etc/passwd.spz", "layers[0].file"),
    ("layers[0].file", "/abs/layer.spz", "layers[0].file"),
    ("layers[0].file", "layers/layer-0.exe", "layers[0].file"),
    ("layers[1].splat_count", -1, "layers[1].splat_count"),
    ("layers[1].aabb.min", [0, 0], "layers[1].aabb.min"),
    ("layers[0].depth_range", [5.0, 1.0], "layers[0].depth_range"),
    ("layers[0].aabb.min", [7, 0, 0], "layers[0].aabb"),
    ("layers[1].id", "layer-0", "layers[1].id"),
    ("layers[1].order", 0, "layers[1].order"),
    ("layers[1].file", "layers/layer-0.spz", "layers[1].file"),
    ("objects[0].layer", "layer-9", "objects[0].layer"),
    ("objects[0].transform.rotation", [0, 0, 0, 0.5], "objects[0].transform.rotation"),
    ("objects[0].transform.scale", 0, "objects[0].transform.scale"),
    ("objects[0].transform.translation", [0, 1e9, 0], "objects[0].transform.translation[1]"),
    ("objects[0].support_plane.normal", [0, 2, 0], "objects[0].support_plane.normal"),
    ("objects[0].support_plane.kind", "lava", "objects[0].support_plane"),
    ("objects[0].file", "layers/layer-1.spz", "objects[0].file"),
    ("objects[0].local_aabb", DELETE, "objects[0]"),
    ("metrics", {"Bad Key": 1}, "metrics"),
    ("layers[0].colour", "red", "layers[0]"),
])
def test_bad_manifest_names_the_field(path: str, value, field: str) -> None:
    with pytest.raises(BundleFormatError) as err:
        validate_manifest(mutate(path, value))
    assert err.value.field == field, str(err.value)


def test_nan_and_garbage_json_rejected() -> None:
    text = json.dumps(example_manifest()).replace("38.2", "NaN")
    with pytest.raises(BundleFormatError, match="NaN"):
        parse_manifest(text.encode())
    with pytest.raises(BundleFormatError, match="not valid JSON"):
        parse_manifest(b"{not json")
    with pytest.raises(BundleFormatError, match="exceeds"):
        parse_manifest(b" " * (5 * 1024 * 1024))


def test_failed_write_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "scene.json"
    write_manifest(target, example_manifest())
    before = target.read_bytes()
    bad = example_manifest()
    bad["revision"] = -1
    with pytest.raises(BundleFormatError):
        write_manifest(target, bad)
    bad = example_manifest()
    bad["metrics"]["psnr_centre"] = math.inf
    with pytest.raises((BundleFormatError, ValueError)):
        write_manifest(target, bad)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.json"]


def test_example_json_for_typescript_is_current() -> None:
    """web's manifest tests read the same example from shared-formats/examples/scene.json."""
    path = Path(__file__).resolve().parent.parent / "shared-formats" / "examples" / "scene.json"
    assert json.loads(path.read_text()) == example_manifest()
