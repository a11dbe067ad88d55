"""Write the golden vectors in shared-formats/vectors/ (run: make vectors).

Each vector is a small splat file plus ``<name>.json`` holding
- ``source``: the values handed to the writer (already inside the representable range),
- ``expected``: the exact decoded values (float32, from the Python reader),
- ``tolerance``: the largest |source - decoded| the quantisation allows, per field
  (formulas in SPEC.md "Tolerances"),
so every reader (pytest, vitest, the browser) checks both "decodes like the
reference" (1e-6) and "is as close to the source as the format promises".

One vector, ``spz_v4_splat_transform.spz``, is written by an independent
implementation (PlayCanvas splat-transform, which wraps Niantic's library)
from ``ply_sh1.ply``; it needs ``npm ci`` to have been run.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from strata.bundle import SH_C0, Splats, SpzWriteOptions, decode_splats, encode_splats, random_splats
from strata.bundle.spz import COLOR_SCALE, SQRT1_2, ROT_MAG_MAX, decode_spz

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "vectors"  # --out DIR writes elsewhere (the regeneration test)
FLOAT_SLOP = 2e-6  # float32 arithmetic on top of the quantisation bound


def tolerances(fmt: str, version: int | None, fractional_bits: int | None, sh1_bits: int = 5,
               sh_rest_bits: int = 4) -> dict[str, float]:
    """Largest |source - decoded| per field, derived from the bit depths (SPEC.md "Tolerances")."""
    if fmt == "ply":  # float32 storage; scales and opacity go through log / logit
        return {"positions": 1e-6, "log_scales": 1e-5, "rotations": 1e-6, "colors": 1e-6, "alphas": 1e-6,
                "sh1": 1e-6, "sh_rest": 1e-6}
    if fmt == "splat":  # 8-bit colour, alpha and rotation; float32 position and scale
        rot_step = 1.0 / 128.0
        return {"positions": 1e-6, "log_scales": 1e-6, "rotations": 2 * rot_step + FLOAT_SLOP,
                "colors": 0.5 / 255 + FLOAT_SLOP, "alphas": 0.5 / 255 + FLOAT_SLOP, "sh1": 0.0, "sh_rest": 0.0}
    if version == 2:
        e = 0.5 / 127.5
        rot = 3 * e + FLOAT_SLOP  # valid when the source has w >= 1/2 (see SPEC.md)
    else:
        e = 0.5 * SQRT1_2 / ROT_MAG_MAX
        rot = 3 * e + FLOAT_SLOP
    return {
        "positions": 0.5 / (1 << fractional_bits) + FLOAT_SLOP,
        "log_scales": 0.5 / 16 + FLOAT_SLOP,
        "rotations": rot,
        "colors": SH_C0 * 0.5 / (COLOR_SCALE * 255) + FLOAT_SLOP,
        "alphas": 0.5 / 255 + FLOAT_SLOP,
        # a writer may round twice (Niantic's does: to 1/128, then to the bucket)
        "sh1": (0.5 * (1 << (8 - sh1_bits)) + 0.5) / 128 + FLOAT_SLOP,
        "sh_rest": (0.5 * (1 << (8 - sh_rest_bits)) + 0.5) / 128 + FLOAT_SLOP,
    }


def values(s: Splats) -> dict[str, list[float]]:
    r = lambda a: [float(x) for x in np.asarray(a, np.float32).ravel()]  # noqa: E731
    return {"positions": r(s.positions), "scales": r(s.scales), "rotations": r(s.rotations), "colors": r(s.colors),
            "alphas": r(s.alphas), "sh": r(s.sh)}


def write_vector(name: str, data: bytes, source: Splats, fmt: str, note: str, writer: str = "strata") -> None:
    (OUT / name).write_bytes(data)
    decoded = decode_splats(data, name)
    meta: dict = {"file": name, "format": fmt, "writer": writer, "note": note, "count": decoded.count,
                  "sh_degree": decoded.sh_degree, "antialiased": decoded.antialiased}
    version = bits = None
    if fmt == "spz":
        info = decode_spz(data)[1]
        version, bits = info.version, info.fractional_bits
        meta.update(version=version, fractional_bits=bits)
    meta["tolerance"] = tolerances(fmt, version, bits)
    meta["source"] = values(source)
    meta["expected"] = values(decoded)
    text = json.dumps(meta, indent=1)
    (OUT / f"{Path(name).stem}.json").write_text(text + "\n", encoding="utf-8")
    print(f"{name}: {len(data)} bytes, {decoded.count} splats, sh {decoded.sh_degree}", file=sys.stderr)


def v2_friendly(s: Splats) -> Splats:
    """v2 stores xyz and rebuilds w, which is exact only away from w = 0: keep w >= 1/2."""
    q = s.rotations.astype(np.float64)
    q[:, 3] = np.abs(q[:, 3]) + 0.8
    s.rotations = (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32)
    return s


def edge_splats() -> Splats:
    """Values at the ends of every SPZ range (12 fractional bits: |x| < 2048 m)."""
    top = (2**23 - 1) / 4096.0
    positions = [[top, -top, 0.0], [-2048.0, 2047.5, 1 / 4096], [0.0, 0.0, 0.0], [1e-5, -1e-5, 0.5 / 4096],
                 [-0.0, 123.456, -999.999], [2000.0, -2000.0, 2047.0]]
    scales = [[np.exp(-10.0), np.exp(255 / 16 - 10), 1.0], [np.exp(-10.0)] * 3, [np.exp(255 / 16 - 10)] * 3,
              [0.001, 0.01, 0.1], [1.0, 2.0, 3.0], [100.0, 200.0, 300.0]]
    rotations = [[0, 0, 0, -1], [0.5, 0.5, 0.5, 0.5], [-0.5, 0.5, -0.5, 0.5], [0, -1, 0, 0],
                 [SQRT1_2, 0, 0, -SQRT1_2], [0.1, -0.7, 0.7, 0.1]]
    dc_max = 127.5 / (COLOR_SCALE * 255)  # colours reach 0.5 +/- SH_C0 * dc_max
    c_hi, c_lo = 0.5 + SH_C0 * dc_max, 0.5 - SH_C0 * dc_max
    colors = [[c_hi, c_lo, 0.5], [0, 1, 0.5], [c_lo, c_hi, c_hi], [0.25, 0.75, 1.0], [0.5] * 3, [0.0] * 3]
    alphas = [0.0, 1.0, 0.5, 1 / 255, 254 / 255, 0.999]
    return Splats(np.array(positions), np.array(scales), np.array(rotations) /
                  np.linalg.norm(rotations, axis=1, keepdims=True), np.array(colors), np.array(alphas))


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    s = v2_friendly(random_splats(6, 1, seed=21, extent=5.0))
    write_vector("spz_v2_sh1.spz", encode_splats(s, "spz", SpzWriteOptions(version=2)), s, "spz",
                 "version 2: xyz quaternion bytes, w rebuilt")
    s = random_splats(8, 0, seed=31, extent=20.0)
    write_vector("spz_v3_sh0.spz", encode_splats(s, "spz"), s, "spz", "version 3, SH degree 0")
    s = random_splats(5, 3, seed=33, extent=3.0)
    write_vector("spz_v3_sh3.spz", encode_splats(s, "spz"), s, "spz", "version 3, SH degree 3 (15 coefficients)")
    s = edge_splats()
    write_vector("spz_v3_edge.spz", encode_splats(s, "spz", SpzWriteOptions(fractional_bits=12)), s, "spz",
                 "range ends: positions at the 24-bit limit, scales at both log ends, alpha 0 and 1, "
                 "quaternions with a negative largest component and ties")
    s = Splats(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0))
    write_vector("spz_v3_empty.spz", encode_splats(s, "spz"), s, "spz", "zero splats")
    s = random_splats(7, 0, seed=41, extent=50.0)
    s.antialiased = True
    write_vector("spz_v4_sh0.spz", encode_splats(s, "spz", SpzWriteOptions(version=4)), s, "spz",
                 "version 4 (zstd streams), antialiased flag set")
    s = random_splats(4, 2, seed=43, extent=2.0)
    ext = ((0xADBE0099, b"unknown extension payload"), (0x12345678, b""))
    write_vector("spz_v4_sh2_ext.spz", encode_splats(s, "spz", SpzWriteOptions(version=4, extensions=ext)), s, "spz",
                 "version 4 with two extension records of unknown type, which readers skip")
    s = random_splats(6, 1, seed=51, extent=4.0)
    ply = encode_splats(s, "ply")
    write_vector("ply_sh1.ply", ply, s, "ply", "3DGS binary PLY (RDF), SH degree 1")
    s = random_splats(6, 0, seed=61, extent=4.0)
    s.colors = np.clip(s.colors, 0, 1)
    write_vector("splat_basic.splat", encode_splats(s, "splat"), s, "splat", "antimatter15 .splat (RDF)")
    return write_splat_transform_vector(decode_splats(ply, "ply_sh1.ply"))


def write_splat_transform_vector(source: Splats) -> int:
    tool = ROOT / "node_modules" / ".bin" / "splat-transform"
    if not tool.exists():
        print("splat-transform missing: run `npm ci` first", file=sys.stderr)
        return 1
    out = OUT / "spz_v4_splat_transform.spz"
    subprocess.run([str(tool), "-q", "-w", str(OUT / "ply_sh1.ply"), str(out)], check=True)
    write_vector(out.name, out.read_bytes(), source, "spz",
                 "written by @playcanvas/splat-transform (Niantic's library) from ply_sh1.ply", "splat-transform")
    return 0


def write_random_set(seed: int, count: int) -> int:
    """Random files in every format / version / SH degree (cross-language round trips; not committed)."""
    OUT.mkdir(parents=True, exist_ok=True)
    for degree in range(4):
        for version in (2, 3, 4):
            s = random_splats(count, degree, seed=seed + 10 * degree + version, extent=40.0)
            s = v2_friendly(s) if version == 2 else s
            write_vector(f"random_v{version}_sh{degree}.spz", encode_splats(s, "spz", SpzWriteOptions(version=version)),
                         s, "spz", f"random, seed {seed}")
        s = random_splats(count, degree, seed=seed + 10 * degree + 7, extent=40.0)
        write_vector(f"random_sh{degree}.ply", encode_splats(s, "ply"), s, "ply", f"random, seed {seed}")
    s = random_splats(count, 0, seed=seed + 99, extent=40.0)
    s.colors = np.clip(s.colors, 0, 1)
    write_vector("random.splat", encode_splats(s, "splat"), s, "splat", f"random, seed {seed}")
    return 0


USAGE = "usage: make_vectors.py [--out DIR] | --random DIR SEED COUNT"

if __name__ == "__main__":
    args = sys.argv[1:]
    if args[:1] == ["--random"] and len(args) == 4:
        OUT = Path(args[1])
        sys.exit(write_random_set(int(args[2]), int(args[3])))
    if args[:1] == ["--out"] and len(args) == 2:
        OUT = Path(args[1])
    elif args:
        sys.exit(USAGE)
    sys.exit(main())
