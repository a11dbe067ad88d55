"""Cross-check against an independent implementation: PlayCanvas splat-transform (pinned in package.json).

splat-transform 2.7.1 treats PLY and .splat as RDF and SPZ as RUB (Niantic's
convention, and ours), so converting between them flips y and z of positions,
the quaternion and the SH; comparing in our RUB frame must therefore agree.
(Versions >= 3.4 stopped flipping and treat SPZ payloads as PLY-frame data;
these tests would fail on them, which is why the version is pinned.)
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from splat_compare import assert_within

import make_vectors
from strata.bundle import SpzWriteOptions, decode_spz, random_splats, read_splats, write_splats

pytestmark = pytest.mark.node
FLOAT = make_vectors.tolerances("ply", None, None)


def convert(tool: Path, src: Path, dst: Path) -> None:
    subprocess.run([str(tool), "-q", "-w", str(src), str(dst)], check=True, capture_output=True, timeout=120)


@pytest.mark.parametrize("degree", [0, 1, 3])
def test_our_spz_to_their_ply(splat_transform: Path, tmp_path: Path, degree: int) -> None:
    src = random_splats(3000, degree, seed=70 + degree, extent=30.0)
    write_splats(tmp_path / "ours.spz", src)
    convert(splat_transform, tmp_path / "ours.spz", tmp_path / "theirs.ply")
    ours = read_splats(tmp_path / "ours.spz")
    theirs = read_splats(tmp_path / "theirs.ply")
    # They decode our quantised bytes; the PLY they write must hold the values we decode.
    tol = dict(FLOAT, rotations=2e-6, log_scales=2e-5, alphas=2e-6, colors=2e-6)
    assert_within(theirs, ours, tol, "splat-transform(spz -> ply) vs our spz decode")


@pytest.mark.parametrize("degree", [0, 2])
def test_our_ply_to_their_spz_v4(splat_transform: Path, tmp_path: Path, degree: int) -> None:
    src = random_splats(3000, degree, seed=80 + degree, extent=30.0)
    write_splats(tmp_path / "ours.ply", src)
    convert(splat_transform, tmp_path / "ours.ply", tmp_path / "theirs.spz")
    theirs, info = decode_spz((tmp_path / "theirs.spz").read_bytes())
    assert info.version == 4
    assert_within(theirs, src, make_vectors.tolerances("spz", 4, info.fractional_bits),
                  "our decode of splat-transform's SPZ v4 vs the source")


def test_our_splat_to_their_ply(splat_transform: Path, tmp_path: Path) -> None:
    src = random_splats(2000, 0, seed=90, extent=30.0)
    src.colors = src.colors.clip(0, 1)
    write_splats(tmp_path / "ours.splat", src)
    convert(splat_transform, tmp_path / "ours.splat", tmp_path / "theirs.ply")
    ours, theirs = read_splats(tmp_path / "ours.splat"), read_splats(tmp_path / "theirs.ply")
    # Both decode the same 8-bit rotation bytes, but with different offsets ((b - 128) / 128 vs b / 127.5 - 1).
    tol = dict(FLOAT, rotations=2 / 128, colors=2e-6, alphas=2e-6, log_scales=2e-6)
    assert_within(theirs, ours, tol, "splat-transform(.splat -> ply) vs our .splat decode")


def test_their_spz_v3_reads_too(splat_transform: Path, tmp_path: Path) -> None:
    src = random_splats(500, 1, seed=91)
    write_splats(tmp_path / "ours.spz", src, SpzWriteOptions(version=2))
    convert(splat_transform, tmp_path / "ours.spz", tmp_path / "theirs.ply")
    assert read_splats(tmp_path / "theirs.ply").count == 500
