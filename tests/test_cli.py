"""The `strata` console script: bundle info / convert, and errors as messages, not tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from conftest import VECTORS

from strata.bundle import read_splats
from strata.bundle.spz import decode_spz


def strata(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "strata.cli", *args], capture_output=True, text=True, timeout=60)


def test_info_reports_header_facts() -> None:
    result = strata("bundle", "info", str(VECTORS / "spz_v4_sh2_ext.spz"), "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert (info["format"], info["version"], info["count"], info["sh_degree"]) == ("spz", 4, 4, 2)


def test_convert_between_formats(tmp_path: Path) -> None:
    src = VECTORS / "ply_sh1.ply"
    assert strata("bundle", "convert", str(src), str(tmp_path / "a.spz")).returncode == 0
    assert decode_spz((tmp_path / "a.spz").read_bytes())[1].version == 3
    assert strata("bundle", "convert", str(tmp_path / "a.spz"), str(tmp_path / "b.spz"), "--spz-version", "4").returncode == 0
    assert decode_spz((tmp_path / "b.spz").read_bytes())[1].version == 4
    assert strata("bundle", "convert", str(tmp_path / "b.spz"), str(tmp_path / "c.splat")).returncode == 0
    assert read_splats(tmp_path / "c.splat").count == read_splats(src).count


def test_bad_file_is_a_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.spz"
    bad.write_bytes(b"NGSP" + bytes(40))
    result = strata("bundle", "info", str(bad))
    assert result.returncode == 2
    assert result.stderr.startswith("strata: error: spz: header.version") and "Traceback" not in result.stderr
    result = strata("bundle", "convert", str(VECTORS / "ply_sh1.ply"), str(tmp_path / "x.obj"))
    assert result.returncode == 2 and "unknown format 'obj'" in result.stderr
    assert not (tmp_path / "x.obj").exists()


def test_generate_writes_panorama_and_ground_truth(tmp_path: Path) -> None:
    import numpy as np
    from PIL import Image

    out = tmp_path / "scene"
    result = strata("generate", "--prompt", "a beach with a boat and a zorblat", "--seed", "7", "--width", "128",
                    "--supersample", "1", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "ignored words: zorblat" in result.stdout
    with Image.open(out / "panorama.png") as pano:
        assert pano.size == (128, 64)
    depth = np.load(out / "ground_truth" / "depth.npy")
    assert depth.shape == (64, 128) and np.isfinite(depth).all()
    with Image.open(out / "ground_truth" / "instances.png") as im:
        ids = np.asarray(im)
    known = {o["id"] for o in json.loads((out / "ground_truth" / "instances.json").read_text())}
    assert set(np.unique(ids)) <= known
    bad = strata("generate", "--prompt", "x", "--width", "99999", "--out", str(tmp_path / "bad"))
    assert bad.returncode == 2 and "width" in bad.stderr and not (tmp_path / "bad").exists()
