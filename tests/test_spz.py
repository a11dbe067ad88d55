"""SPZ writer / reader: byte layout, round trips within the quantisation, range handling."""

from __future__ import annotations

import gzip
import struct

import numpy as np
import pytest
from splat_compare import assert_within, quat_error

from strata.bundle import BundleFormatError, Splats, SpzWriteOptions, decode_spz, encode_spz, random_splats
from strata.bundle.spz import stream_sizes

import make_vectors  # shared-formats/ is on sys.path via conftest


def one_splat(position=(1.0, -2.0, 0.5), rotation=(0, 0, 0, 1.0)) -> Splats:
    return Splats(np.array([position]), np.array([[0.1, 0.2, 0.3]]), np.array([rotation]),
                  np.array([[0.5, 0.25, 1.0]]), np.array([0.75]))


def test_v3_byte_layout_of_one_splat() -> None:
    raw = gzip.decompress(encode_spz(one_splat()))
    magic, version, count, degree, bits, flags, reserved = struct.unpack_from("<IIIBBBB", raw)
    assert (raw[:4], version, count, degree, bits, flags, reserved) == (b"NGSP", 3, 1, 0, 12, 0, 0)
    assert len(raw) == 16 + sum(stream_sizes(1, 0, 3)) == 16 + 9 + 1 + 3 + 3 + 4
    # x = 1.0 m -> 4096 = 0x001000; y = -2.0 -> -8192 = 0xFFE000 (two's complement, 24 bits)
    assert raw[16:25] == bytes([0x00, 0x10, 0x00, 0x00, 0xE0, 0xFF, 0x00, 0x08, 0x00])
    assert raw[25] == round(0.75 * 255)
    assert raw[26] == 128  # colour 0.5 -> dc 0 -> 127.5 rounds up
    assert raw[29:32] == bytes(int(np.floor((np.log(s) + 10) * 16 + 0.5)) for s in (0.1, 0.2, 0.3))
    # identity quaternion: largest is w (index 3), the other three are zero
    assert struct.unpack_from("<I", raw, 32)[0] == 3 << 30


def test_v4_layout_header_toc_and_streams() -> None:
    data = encode_spz(random_splats(10, 1, seed=3), SpzWriteOptions(version=4))
    magic, version, count, degree, bits, flags, streams, toc = struct.unpack_from("<IIIBBBBI", data)
    assert (data[:4], version, count, degree, bits, flags, streams, toc) == (b"NGSP", 4, 10, 1, 12, 0, 6, 32)
    assert data[20:32] == bytes(12)
    sizes = [struct.unpack_from("<QQ", data, 32 + 16 * i) for i in range(6)]
    assert [u for _, u in sizes] == stream_sizes(10, 1, 4)
    assert 32 + 6 * 16 + sum(c for c, _ in sizes) == len(data)
    assert data[32 + 96:32 + 100] == b"\x28\xb5\x2f\xfd"  # each stream is a zstd frame


@pytest.mark.parametrize("version", [2, 3, 4])
@pytest.mark.parametrize("degree", [0, 1, 2, 3])
def test_round_trip_within_quantisation(version: int, degree: int) -> None:
    src = random_splats(2000, degree, seed=100 * version + degree)
    if version == 2:
        src = make_vectors.v2_friendly(src)
    data = encode_spz(src, SpzWriteOptions(version=version))
    got, info = decode_spz(data)
    assert (info.version, info.count, info.sh_degree) == (version, 2000, degree)
    assert_within(got, src, make_vectors.tolerances("spz", version, info.fractional_bits), f"v{version} sh{degree}")


def test_quantisation_error_is_not_trivially_zero() -> None:
    """The tolerance is tight: the measured error uses most of it (a too-loose bound would hide bugs)."""
    src = random_splats(5000, 3, seed=9)
    got, info = decode_spz(encode_spz(src))
    tol = make_vectors.tolerances("spz", 3, info.fractional_bits)
    assert np.abs(got.positions - src.positions).max() > 0.8 * (tol["positions"] - 2e-6)
    assert np.abs(np.log(got.scales / src.scales)).max() > 0.9 * (tol["log_scales"] - 2e-6)


def test_q_and_minus_q_encode_identically() -> None:
    q = random_splats(200, 0, seed=4)
    flipped = q.subset(np.arange(200))
    flipped.rotations = -flipped.rotations
    for version in (2, 3, 4):
        assert encode_spz(q, SpzWriteOptions(version=version)) == encode_spz(flipped, SpzWriteOptions(version=version))


def test_deterministic_bytes_and_antialiased_flag() -> None:
    s = random_splats(100, 1, seed=5)
    s.antialiased = True
    for version in (3, 4):
        a, b = encode_spz(s, SpzWriteOptions(version=version)), encode_spz(s, SpzWriteOptions(version=version))
        assert a == b
        got, info = decode_spz(a)
        assert got.antialiased and info.flags & 1


def test_out_of_range_values_clamp_to_the_range_ends() -> None:
    s = one_splat()
    s.scales[:] = [[1e-9, 1e6, 1.0]]
    s.colors[:] = [[-5.0, 5.0, 0.5]]
    s.alphas[:] = [1.5]
    got, _ = decode_spz(encode_spz(s))
    np.testing.assert_allclose(np.log(got.scales[0]), [-10.0, 255 / 16 - 10, 0.0], atol=1 / 32)
    dc_end = 127.5 / (0.15 * 255) * 0.28209479177387814
    np.testing.assert_allclose(got.colors[0, :2], [0.5 - dc_end, 0.5 + dc_end], atol=0.004)
    assert got.alphas[0] == 1.0


def test_fractional_bits_shrink_for_large_scenes() -> None:
    s = one_splat(position=(5000.0, 0.0, -3000.0))
    got, info = decode_spz(encode_spz(s))
    assert info.fractional_bits == 10  # 5000 m needs 13 integer bits + sign
    np.testing.assert_allclose(got.positions[0], [5000.0, 0.0, -3000.0], atol=0.5 / 1024)


def test_explicit_fractional_bits_that_do_not_fit_name_positions() -> None:
    with pytest.raises(BundleFormatError) as err:
        encode_spz(one_splat(position=(3000.0, 0, 0)), SpzWriteOptions(fractional_bits=12))
    assert err.value.field == "positions"
    with pytest.raises(BundleFormatError, match="24-bit"):
        encode_spz(one_splat(position=(1e9, 0, 0)))


@pytest.mark.parametrize("field,index", [("positions", 0), ("scales", 1), ("rotations", 2), ("alphas", 0)])
def test_writer_rejects_nan_naming_the_field(field: str, index: int) -> None:
    s = random_splats(4, 0, seed=1)
    arr = getattr(s, field)
    arr.reshape(4, -1)[1, min(index, arr.reshape(4, -1).shape[1] - 1)] = np.nan
    with pytest.raises(BundleFormatError) as err:
        encode_spz(s)
    assert err.value.field == f"{field}[1]"


def test_smallest_three_is_more_accurate_than_v2_near_w_zero() -> None:
    s = random_splats(500, 0, seed=8)
    s.rotations[:, 3] = 0.01  # w near zero: v2's rebuilt w is poorly conditioned
    s.rotations /= np.linalg.norm(s.rotations, axis=1, keepdims=True)
    e2 = quat_error(decode_spz(encode_spz(s, SpzWriteOptions(version=2)))[0].rotations, s.rotations)
    e3 = quat_error(decode_spz(encode_spz(s, SpzWriteOptions(version=3)))[0].rotations, s.rotations)
    assert e3 < 0.003 < e2


def test_extensions_only_in_v4() -> None:
    with pytest.raises(BundleFormatError) as err:
        encode_spz(one_splat(), SpzWriteOptions(version=3, extensions=((1, b"x"),)))
    assert err.value.field == "extensions"
    with pytest.raises(BundleFormatError) as err:
        encode_spz(one_splat(), SpzWriteOptions(version=5))
    assert err.value.field == "version"
