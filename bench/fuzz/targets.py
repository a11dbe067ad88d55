"""The parsers the fuzz bench drives: each takes untrusted bytes and may only fail with its own error type.

A target is (seed inputs, the call, the exception types that count as a clean refusal). Anything else a
call raises -- IndexError, struct.error, a numpy error, RecursionError, MemoryError -- is a finding.
Imports are inside ``load_targets`` so the coverage-guided driver can instrument them (atheris).
"""

from __future__ import annotations

import gzip
import io
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
VECTORS = ROOT / "shared-formats" / "vectors"
EXAMPLES = ROOT / "shared-formats" / "examples"
REGRESSIONS = ROOT / "tests" / "fuzz_vectors"  # every finding, kept as a regression vector per target


@dataclass(frozen=True)
class Target:
    name: str
    seeds: list[bytes]
    call: Callable[[bytes], object]
    refusals: tuple[type[BaseException], ...]


def _vectors(suffix: str) -> list[bytes]:
    return [p.read_bytes() for p in sorted(VECTORS.glob(f"*{suffix}"))]


def _regressions(name: str) -> list[bytes]:
    folder = REGRESSIONS / name
    return [p.read_bytes() for p in sorted(folder.glob("*.bin"))] if folder.is_dir() else []


def _png(width: int, height: int, mode: str = "RGB") -> bytes:
    import numpy as np
    from PIL import Image

    channels = {"RGB": 3, "RGBA": 4, "L": 1}[mode]  # a smooth image: a small file, so mutations reach the pixels
    pixels = (np.add.outer(np.arange(height), np.arange(width)) % 256).astype(np.uint8)[..., None].repeat(channels, 2)
    buf = io.BytesIO()
    Image.fromarray(pixels[..., 0] if channels == 1 else pixels, mode).save(buf, format="PNG")
    return buf.getvalue()


def _jpeg(width: int, height: int) -> bytes:
    import numpy as np
    from PIL import Image

    gradient = np.linspace(0, 255, width).astype(np.uint8)[None, :, None].repeat(height, 0).repeat(3, 2)
    buf = io.BytesIO()
    Image.fromarray(gradient).save(buf, format="JPEG", quality=70)
    return buf.getvalue()


def load_targets() -> dict[str, Target]:
    from strata.api.errors import ApiError
    from strata.api.handlers import CREATE_FIELDS, _int, _validated_panorama, json_object, prompt_fields
    from strata.bundle.dot_splat import decode_splat
    from strata.bundle.errors import BundleFormatError
    from strata.bundle.gltf import decode_glb_splats, encode_glb, SplatNode
    from strata.bundle.manifest import parse_manifest
    from strata.bundle.ply import decode_ply
    from strata.bundle.spz import decode_spz
    from strata.pipeline.compose import EditError, parse_edit

    spz = _vectors(".spz")
    spz += [gzip.decompress(d) for d in spz if d[:2] == b"\x1f\x8b"]  # the inner stream too, or most inputs die at the CRC
    scene = (EXAMPLES / "scene.json").read_bytes()
    manifest = json.loads(scene)

    from strata.bundle.io import decode_splats
    nodes = [SplatNode(f"layer-{i}", decode_splats(d, "v.spz")) for i, d in enumerate(_vectors(".spz")[:2])]
    glb = [encode_glb(nodes), encode_glb(nodes[:1], {"strata": {"scene_id": "fuzz"}})]

    def spz_call(data: bytes):
        # a gunzipped seed is fuzzed inside and re-wrapped, so the gzip layer is not what every input meets
        inner = data[:4] == b"NGSP" and len(data) > 4 and data[4] in (2, 3)  # v2 / v3 live inside gzip; v4 is bare
        return decode_spz(gzip.compress(data, mtime=0) if inner else data)

    def http_call(data: bytes):
        body = json_object(data)
        if "edits" in body or "object" in body or "layer" in body:
            edits = body.get("edits", [body])
            if not isinstance(edits, list):
                raise ApiError(400, "bad_field", "edits must be a list", "edits")
            return [parse_edit(e, manifest, f"edits[{i}]") for i, e in enumerate(edits[:256])]
        prompt_fields(body, CREATE_FIELDS)
        return _int(body, "width", 2048, 64, 8192)

    http_seeds = [json.dumps(b).encode() for b in (
        {"prompt": "a living room with a sofa", "seed": 3, "width": 512, "backend": "procedural"}, {"prompt": "", "seed": 0},
        {"base_revision": 1, "edits": [{"object": manifest["objects"][0]["id"] if manifest["objects"] else "obj-1",
                                        "transform": {"translation": [0.5, 0, 0], "rotation": [0, 0, 0, 1], "scale": 1.0}}]},
        {"edits": [{"layer": manifest["layers"][0]["id"], "visible": False}]})]

    return {
        "spz": Target("spz", spz + _regressions("spz"), spz_call, (BundleFormatError,)),
        "ply": Target("ply", _vectors(".ply") + _regressions("ply"), decode_ply, (BundleFormatError,)),
        "splat": Target("splat", _vectors(".splat") + _regressions("splat"), decode_splat, (BundleFormatError,)),
        "scene_json": Target("scene_json", [scene, json.dumps(manifest, indent=None).encode()] + _regressions("scene_json"), parse_manifest, (BundleFormatError,)),
        "glb": Target("glb", glb + _regressions("glb"), decode_glb_splats, (BundleFormatError,)),
        "image": Target("image", [_png(512, 256), _png(300, 150, "RGBA"), _png(256, 128, "L"), _jpeg(512, 256)] + _regressions("image"),
                        _validated_panorama, (ApiError,)),
        "http_body": Target("http_body", http_seeds + _regressions("http_body"), http_call, (ApiError, EditError)),
    }
