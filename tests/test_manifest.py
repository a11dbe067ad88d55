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


EXAMPLES = Path(__file__).resolve().parent.parent / "shared-formats" / "examples"
INVALID = json.loads((EXAMPLES / "invalid-scenes.json").read_text())["cases"]


def mutate(case: dict) -> dict:
    m = example_manifest()
    target = m
    keys = [int(k) if k.isdigit() else k for k in case["path"].replace("[", ".").replace("]", "").split(".")]
    for key in keys[:-1]:
        target = target[key]
    if case.get("delete"):
        del target[keys[-1]]
    else:
        target[keys[-1]] = case["value"]
    return m


@pytest.mark.parametrize("case", INVALID, ids=[f"{c['path']}->{c['field']}" for c in INVALID])
def test_bad_manifest_names_the_field(case: dict) -> None:
    with pytest.raises(BundleFormatError) as err:
        validate_manifest(mutate(case))
    assert err.value.field == case["field"], str(err.value)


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


def test_invalid_cases_cover_the_rules() -> None:
    assert len(INVALID) >= 25
