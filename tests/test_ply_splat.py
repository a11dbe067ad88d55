"""PLY (3DGS layout, RDF) and antimatter15 .splat: round trips, frames, defensive parsing."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from splat_compare import assert_within

import make_vectors
from strata.bundle import BundleFormatError, decode_splats, encode_splats, random_splats
from strata.bundle.dot_splat import decode_splat, encode_splat
from strata.bundle.ply import decode_ply, encode_ply
from strata.bundle.splats import flip_yz


def sh_basis(d: np.ndarray) -> np.ndarray:  # [M, 3] unit -> [M, 15], the 3DGS real SH basis without C0
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    xx, yy, zz = x * x, y * y, z * z
    return np.stack([
        -y, z, -x,
        x * y, y * z, 2 * zz - xx - yy, x * z, xx - yy,
        y * (3 * xx - yy), x * y * z, y * (4 * zz - xx - yy), z * (2 * zz - 3 * xx - 3 * yy),
        x * (4 * zz - xx - yy), z * (xx - yy), x * (xx - 3 * yy),
    ], axis=1)


def test_ply_round_trip_is_exact_in_float32() -> None:
    src = random_splats(300, 3, seed=2)
    got = decode_ply(encode_ply(src))
    assert_within(got, src, make_vectors.tolerances("ply", None, None), "ply")


def test_ply_file_is_rdf() -> None:
    src = random_splats(3, 0, seed=1)
    data = encode_ply(src)
    body = data[data.index(b"end_header\n") + 11:]
    row = np.frombuffer(body, "<f4").reshape(3, -1)[0]
    np.testing.assert_allclose(row[:3], src.positions[0] * [1, -1, -1], rtol=1e-6)
    q = src.rotations[0]  # file holds w x y z of the RDF rotation: (w, x, -y, -z)
    np.testing.assert_allclose(row[-4:], [q[3], q[0], -q[1], -q[2]], rtol=1e-6)


def test_sh_sign_table_is_the_frame_change() -> None:
    """Colour seen along d in RUB == colour seen along F d in RDF, for every SH coefficient."""
    src = random_splats(1, 3, seed=7)
    rdf = flip_yz(src)
    dirs = np.random.default_rng(0).normal(size=(64, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    rub_colour = sh_basis(dirs) @ src.sh[0]
    rdf_colour = sh_basis(dirs * [1, -1, -1]) @ rdf.sh[0]
    np.testing.assert_allclose(rdf_colour, rub_colour, atol=1e-6)


def test_splat_round_trip_and_frame() -> None:
    src = random_splats(500, 0, seed=3)
    src.colors = np.clip(src.colors, 0, 1)
    data = encode_splat(src)
    assert len(data) == 32 * 500
    first = struct.unpack_from("<3f", data)
    np.testing.assert_allclose(first, src.positions[0] * [1, -1, -1], rtol=1e-6)
    got = decode_splat(data)
    assert_within(got, src, make_vectors.tolerances("splat", None, None), ".splat")


def ply_with(header_lines: list[str], body: bytes) -> bytes:
    return ("\n".join(["ply", *header_lines, "end_header"]) + "\n").encode() + body


GOOD_PROPS = ["x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
              "rot_0", "rot_1", "rot_2", "rot_3"]


def minimal_ply(count: int, values: np.ndarray | None = None, fmt: str = "binary_little_endian 1.0") -> bytes:
    lines = [f"format {fmt}", f"element vertex {count}"] + [f"property float {p}" for p in GOOD_PROPS]
    if values is None:
        values = np.tile(np.array([0, 0, 0, 0, 0, 0, 0, -3, -3, -3, 1, 0, 0, 0], np.float32), (count, 1))
    return ply_with(lines, values.astype("<f4").tobytes())


def test_infinite_opacity_is_the_alpha_limit() -> None:
    values = np.tile(np.array([0, 0, 0, 0, 0, 0, 0, -3, -3, -3, 1, 0, 0, 0], np.float32), (2, 1))
    values[:, 6] = [np.inf, -np.inf]
    np.testing.assert_allclose(decode_ply(minimal_ply(2, values)).alphas, [1.0, 0.0], atol=1e-30)
    values[0, 6] = np.nan
    with pytest.raises(BundleFormatError) as err:
        decode_ply(minimal_ply(2, values))
    assert err.value.field == "property.opacity[0]"


def test_minimal_ply_decodes() -> None:
    got = decode_ply(minimal_ply(2))
    assert got.count == 2 and got.sh_degree == 0
    np.testing.assert_allclose(got.alphas, 0.5)


@pytest.mark.parametrize("column,field", [(0, "property.x[1]"), (7, "property.scale_0[1]"), (12, "property.rot_2[1]")])
def test_ply_nan_or_inf_names_the_property(column: int, field: str) -> None:
    values = np.tile(np.array([0, 0, 0, 0, 0, 0, 0, -3, -3, -3, 1, 0, 0, 0], np.float32), (3, 1))
    values[1, column] = np.inf if column == 7 else np.nan
    with pytest.raises(BundleFormatError) as err:
        decode_ply(minimal_ply(3, values))
    assert err.value.field == field


@pytest.mark.parametrize("data,field", [
    (b"plx\nformat binary_little_endian 1.0\nend_header\n", "header.magic"),
    (b"ply\nformat binary_little_endian 1.0\nelement vertex 1\n", "header"),
    (b"ply\n" + b"comment " + b"x" * 70000 + b"\nend_header\n", "header"),
    (minimal_ply(1, fmt="ascii 1.0"), "header.format"),
    (minimal_ply(1, fmt="binary_big_endian 1.0"), "header.format"),
    (minimal_ply(5)[:-10], "body"),
    (ply_with(["format binary_little_endian 1.0", "element vertex 4000000000", "property float x"], b""),
     "header.element.vertex"),
    (ply_with(["format binary_little_endian 1.0", "element vertex 1", "property list uchar int vertex_indices"], b""),
     "header line 4"),
    (ply_with(["format binary_little_endian 1.0", "element vertex 1", "property float128 x"], b""),
     "header.property.x"),
    (ply_with(["format binary_little_endian 1.0", "element vertex 1", "property float x"], b"\0" * 4),
     "property.y"),
])
def test_ply_bad_input_names_the_field(data: bytes, field: str) -> None:
    with pytest.raises(BundleFormatError) as err:
        decode_ply(data)
    assert err.value.field == field, str(err.value)


def test_ply_bad_f_rest_count() -> None:
    lines = ["format binary_little_endian 1.0", "element vertex 1"] + [f"property float {p}" for p in GOOD_PROPS]
    lines += [f"property float f_rest_{i}" for i in range(5)]
    with pytest.raises(BundleFormatError) as err:
        decode_ply(ply_with(lines, b"\0" * 4 * 19))
    assert err.value.field == "property.f_rest"


def test_ply_skips_elements_before_vertices() -> None:
    lines = ["format binary_little_endian 1.0", "element camera 2", "property double f", "element vertex 1"]
    lines += [f"property float {p}" for p in GOOD_PROPS]
    body = b"\0" * 16 + np.array([[1, 2, 3, 0, 0, 0, 0, -3, -3, -3, 1, 0, 0, 0]], "<f4").tobytes()
    got = decode_ply(ply_with(lines, body))
    np.testing.assert_allclose(got.positions[0], [1, -2, -3])


def test_splat_bad_sizes_and_nan() -> None:
    with pytest.raises(BundleFormatError) as err:
        decode_splat(b"\0" * 33)
    assert err.value.field == "size"
    bad = bytearray(encode_splat(random_splats(2, 0, seed=1)))
    struct.pack_into("<f", bad, 32 + 12, float("nan"))
    with pytest.raises(BundleFormatError) as err:
        decode_splat(bytes(bad))
    assert err.value.field == "scale[1]"


def test_sniffing_picks_the_format() -> None:
    s = random_splats(5, 0, seed=1)
    for fmt, name in (("spz", "a.spz"), ("ply", "a.ply"), ("splat", "a.splat")):
        assert decode_splats(encode_splats(s, fmt), name).count == 5
    with pytest.raises(BundleFormatError) as err:
        decode_splats(b"hello world", "a.txt")
    assert err.value.field == "format"
