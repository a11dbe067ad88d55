"""Panoramas as they come (strata.ops.panorama_input): nearly 2:1 resampled, unscanned poles and a
nadir patch found and filled, dark night skies and plain floors left alone; the CLI and the upload
take them."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from strata.ops.panorama_input import InputConfig, PanoramaInputError, normalise_panorama, panorama_size

def scene(h: int, w: int | None = None, seed: int = 0) -> np.ndarray:
    """[h, w, 3] uint8: smooth colour over the sphere (wrapping at the seam) with a little noise, never near black."""
    w = 2 * h if w is None else w
    lon = (np.arange(w) + 0.5) / w * 2 * np.pi
    lat = np.pi / 2 - (np.arange(h) + 0.5) / h * np.pi
    lon, lat = np.meshgrid(lon, lat)
    base = np.stack([120 + 50 * np.sin(lat) + 30 * np.cos(lon),
                     110 + 40 * np.cos(2 * lat) + 25 * np.sin(2 * lon),
                     100 - 45 * np.sin(lat) + 20 * np.cos(3 * lon + lat)], axis=-1)
    noise = np.random.default_rng(seed).normal(0, 2, base.shape)
    return np.clip(base + noise, 30, 225).astype(np.uint8)


def png_bytes(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    return buf.getvalue()


def test_nearly_2_to_1_is_resampled_with_a_note() -> None:
    rgb, unknown, notes = normalise_panorama(scene(591, 1181))
    assert rgb.shape == (591, 1182, 3) and rgb.dtype == np.uint8 and unknown.shape == (591, 1182)
    assert not unknown.any()
    assert notes == ["resampled 1181x591 to 1182x591 (aspect 1.998 -> 2:1)"]
    shrunk, _, notes = normalise_panorama(scene(100, 203))  # 2.03: shrinking
    assert shrunk.shape == (100, 200, 3) and notes[0].startswith("resampled 203x100 to 200x100")


def test_exactly_2_to_1_comes_through_untouched() -> None:
    given = scene(64)
    rgb, unknown, notes = normalise_panorama(given)
    assert np.array_equal(rgb, given) and not unknown.any() and notes == []


def test_far_from_2_to_1_is_refused_naming_the_image() -> None:
    with pytest.raises(PanoramaInputError, match=r"2:1.*1000x400") as info:
        normalise_panorama(scene(400, 1000))
    assert info.value.field == "image" and isinstance(info.value, ValueError)
    with pytest.raises(PanoramaInputError):
        panorama_size(1000, 400)
    assert panorama_size(1181, 591) == (1182, 591)
    with pytest.raises(ValueError, match="input.aspect_tolerance"):
        normalise_panorama(scene(32), InputConfig(aspect_tolerance=-1))


def test_a_black_zenith_cap_is_found_and_filled_continuously() -> None:
    given = scene(128)
    given[:11] = 0
    rgb, unknown, notes = normalise_panorama(given)
    assert unknown[:11].all() and not unknown[11:].any()
    assert notes == ["rows 0-10 at the zenith are unscanned (black): filled"]
    assert (rgb.max(axis=2) <= InputConfig().black_level).mean(axis=1).max() == 0  # no near-black row is left
    step = np.abs(rgb[10].astype(float) - rgb[11].astype(float)).mean()
    black_step = np.abs(given[10].astype(float) - given[11].astype(float)).mean()
    assert step < 6 and black_step > 50
    assert np.array_equal(rgb[11:], given[11:])  # the scanned pixels are kept as they were


def test_a_ragged_black_nadir_is_filled_with_its_edge() -> None:
    given = scene(128)
    given[-8:] = 0
    given[-9, ::3] = 0  # the stitcher's edge: a third of the next row is black too
    rgb, unknown, notes = normalise_panorama(given)
    assert notes == ["rows 120-127 at the nadir are unscanned (black): filled"]
    assert unknown[-8:].all() and unknown[-9].sum() == len(range(0, 256, 3)) and not unknown[:-9].any()
    assert rgb[-9:].max(axis=2).min() > InputConfig().black_level


def test_a_dark_night_sky_is_not_taken_for_a_cap() -> None:
    rng = np.random.default_rng(1)
    given = scene(128)
    given[:61] = rng.integers(0, 13, (61, 256, 3), dtype=np.uint8)
    given[rng.integers(0, 61, 40), rng.integers(0, 256, 40)] = 255
    rgb, unknown, _ = normalise_panorama(given)
    assert not unknown.any() and np.array_equal(rgb, given)


def test_a_starry_black_sky_is_kept_with_a_note() -> None:
    rng = np.random.default_rng(2)
    given = scene(128)
    given[:20] = 0
    given[rng.integers(0, 20, 60), rng.integers(0, 256, 60)] = 255  # 1.2 % of the run: stars
    rgb, unknown, notes = normalise_panorama(given)
    assert not unknown.any() and np.array_equal(rgb, given)
    assert len(notes) == 1 and "night sky" in notes[0] and "kept" in notes[0]


def test_a_tripod_disc_at_the_nadir_is_flagged_and_filled() -> None:
    given = scene(128)
    given[-6:] = 90
    rgb, unknown, notes = normalise_panorama(given)
    # the disc and, for the blend at its edge, patch_margin (1) px beyond it
    assert unknown[-7:].all() and not unknown[:-7].any()
    assert notes == ["rows 121-127 at the nadir hold a flat patch (rgb 90,90,90: a tripod or logo) reaching 10 degrees from it: filled"]
    step = np.abs(rgb[-7].astype(float) - rgb[-8].astype(float)).mean()
    assert step < 6 and np.abs(rgb[-6:].astype(float) - 90).mean() > 20
    assert np.array_equal(rgb[:-7], given[:-7])


def disc(h: int, off_nadir: float, radius: float) -> np.ndarray:
    """[h, 2h] bool: the pixels within ``radius`` degrees of a point ``off_nadir`` degrees from the nadir."""
    w = 2 * h
    lon, lat = np.meshgrid((np.arange(w) + 0.5) / w * 2 * np.pi, np.pi / 2 - (np.arange(h) + 0.5) / h * np.pi)
    centre = np.radians(off_nadir - 90)
    cos = np.cos(lat) * np.cos(lon) * np.cos(centre) + np.sin(lat) * np.sin(centre)
    return cos > np.cos(np.radians(radius))


def test_an_off_centre_logo_with_lettering_is_flagged_whole() -> None:
    given = scene(256)
    logo = disc(256, 5, 15)
    given[logo] = (200, 40, 40)
    lettering = disc(256, 5, 11) & ~disc(256, 5, 8) & (np.arange(512) % 16 < 8)[None, :]  # a ring of dark marks inside it
    given[lettering] = 20
    rgb, unknown, notes = normalise_panorama(given)
    assert unknown[logo].all() and len(notes) == 1 and "200,40,40" in notes[0]
    grown = cv2.dilate(logo.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)  # patch_margin: 1 px
    assert not (unknown & ~grown).any()
    assert np.abs(rgb[logo].astype(float) - (200, 40, 40)).max(axis=1).min() > 30  # nothing of it is left


def test_the_wide_fill_matches_the_full_resolution_one() -> None:
    """fill_unknown solves a wide panorama's membrane small and upsamples it: against solving it whole."""
    from strata.ops.panorama_input import fill_unknown

    given = scene(256)
    unknown = np.zeros((256, 512), bool)
    unknown[:30] = True
    unknown[-20:] = True
    unknown[100:120, 500:] = unknown[100:120, :10] = True  # across the seam
    full = fill_unknown(given, unknown, max_width=512)
    fast = fill_unknown(given, unknown, max_width=128)
    assert np.array_equal(fast[~unknown], given[~unknown])
    assert np.abs(fast[unknown].astype(float) - full[unknown].astype(float)).mean() < 3


def test_plain_ground_in_rendered_panoramas_is_not_a_patch() -> None:
    """Rendered floors and sand are flat near the nadir too, but fade out instead of ending at an edge."""
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama

    for prompt in ("a desert", "a beach at sunset", "a living room", "a city street at night"):
        given = generate_panorama(prompt, 3, PanoramaConfig(width=256, supersample=1)).rgb
        rgb, unknown, notes = normalise_panorama(given)
        assert notes == [] and not unknown.any() and np.array_equal(rgb, given), prompt


def strata(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "strata.cli", *args], capture_output=True, text=True, timeout=300)


def test_cli_takes_a_nearly_2_to_1_panorama_and_keeps_the_original(tmp_path: Path) -> None:
    given = scene(64, 127)
    given[:4] = 0
    (tmp_path / "in.png").write_bytes(png_bytes(given))
    out = tmp_path / "scene"
    r = strata("generate", "--image", str(tmp_path / "in.png"), "--out", str(out), "--panorama-only")
    assert r.returncode == 0, r.stderr
    assert "strata: note: resampled 127x64 to 128x64 (aspect 1.984 -> 2:1)" in r.stdout
    assert "strata: note: rows 0-3 at the zenith are unscanned (black): filled" in r.stdout
    assert not (out / "scene.json").exists()  # --panorama-only is honoured for --image
    assert np.array_equal(np.asarray(Image.open(out / "panorama.original.png")), given)
    assert np.asarray(Image.open(out / "panorama.png")).shape == (64, 128, 3)
    meta = json.loads((out / "panorama.json").read_text())
    assert meta["width"] == 128 and meta["original_size"] == [127, 64] and len(meta["input_notes"]) == 2


def test_cli_refuses_what_cannot_be_a_panorama(tmp_path: Path) -> None:
    (tmp_path / "wide.png").write_bytes(png_bytes(scene(40, 100)))
    r = strata("generate", "--image", str(tmp_path / "wide.png"), "--out", str(tmp_path / "o"), "--panorama-only")
    assert r.returncode == 2 and "--image" in r.stderr and "2:1" in r.stderr and "100x40" in r.stderr
    (tmp_path / "tiny.png").write_bytes(png_bytes(scene(16)))
    r = strata("generate", "--image", str(tmp_path / "tiny.png"), "--out", str(tmp_path / "o"), "--panorama-only")
    assert r.returncode == 2 and "--image" in r.stderr and "64..8192" in r.stderr
    assert not (tmp_path / "o").exists()


def test_cli_writes_no_original_when_nothing_changed(tmp_path: Path) -> None:
    (tmp_path / "in.png").write_bytes(png_bytes(scene(32)))
    r = strata("generate", "--image", str(tmp_path / "in.png"), "--out", str(tmp_path / "o"), "--panorama-only")
    assert r.returncode == 0, r.stderr
    assert "note" not in r.stdout and not (tmp_path / "o" / "panorama.original.png").exists()
    assert json.loads((tmp_path / "o" / "panorama.json").read_text())["input_notes"] == []


async def test_server_takes_a_nearly_2_to_1_upload(aiohttp_client, tmp_path: Path) -> None:
    from aiohttp import FormData
    from test_server import app_for, read_events

    given = scene(591, 1181)
    given[-5:] = 0
    client = await aiohttp_client(app_for(tmp_path, {"runner": "local"}))  # uploads are read by the API, before any runner
    form = FormData()
    form.add_field("image", png_bytes(given), filename="pano.png", content_type="image/png")
    created = await client.post("/api/scenes", data=form)
    assert created.status == 202, await created.text()
    ids = await created.json()
    events = await read_events(await client.get(f"/api/jobs/{ids['job_id']}/events"))
    assert events[-1][1] == "done", events[-1]
    folder = tmp_path / "scenes" / ids["scene_id"]
    assert np.asarray(Image.open(folder / "panorama.png")).shape == (591, 1182, 3)
    assert np.array_equal(np.asarray(Image.open(folder / "panorama.original.png")), given)
    meta = json.loads((folder / "panorama.json").read_text())
    assert meta["input_notes"] == ["resampled 1181x591 to 1182x591 (aspect 1.998 -> 2:1)",
                                   "rows 586-590 at the nadir are unscanned (black): filled"]
    scene_json = await (await client.get(f"/api/scenes/{ids['scene_id']}")).json()
    assert scene_json["settings"]["width"] == 1182
    limits = (await (await client.get("/api/backends")).json())["upload"]
    assert limits["aspect"] == 2 and limits["aspect_tolerance"] == InputConfig().aspect_tolerance


async def test_server_refuses_an_upload_far_from_2_to_1(aiohttp_client, tmp_path: Path) -> None:
    from aiohttp import FormData
    from test_server import app_for

    client = await aiohttp_client(app_for(tmp_path, {"runner": "local"}))  # uploads are read by the API, before any runner
    form = FormData()
    form.add_field("image", png_bytes(scene(400, 1000)), filename="pano.png", content_type="image/png")
    response = await client.post("/api/scenes", data=form)
    assert response.status == 400
    error = (await response.json())["error"]
    assert error["field"] == "image" and "2:1" in error["message"] and "1000x400" in error["message"]
