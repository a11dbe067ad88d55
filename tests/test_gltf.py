"""glTF 2.0 + KHR_gaussian_splatting (Release Candidate): export, our importer, and two independent checks --
Khronos' glTF-Validator on what we write, PlayCanvas splat-transform's .glb writer read by our importer."""

from __future__ import annotations

import json
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from splat_compare import assert_within

from strata.bundle import BundleFormatError, SH_C0, decode_splats, encode_splats, random_splats, write_splats
from strata.bundle.gltf import (EXTENSION, PREFIX, SplatNode, _world_by_covariance, decode_glb, encode_glb,
                                export_bundle_glb, node_to_world, parse_glb, srgb_to_linear, world_splats)
from strata.bundle.scene_bundle import load_bundle_splats, object_to_world, write_layer_bundle
from strata.ops.rasterize_reference import quaternion_to_matrix

REPO = Path(__file__).resolve().parent.parent
EXACT = {"positions": 0.0, "log_scales": 0.0, "rotations": 1e-7, "colors": 2e-7, "alphas": 0.0, "sh1": 0.0, "sh_rest": 0.0}
WORLD = {"positions": 2e-5, "log_scales": 2e-6, "rotations": 2e-6, "colors": 2e-7, "alphas": 0.0, "sh1": 2e-5, "sh_rest": 2e-5}


def covariances(s) -> np.ndarray:  # [N, 3, 3]
    r = quaternion_to_matrix(s.rotations.astype(np.float64))
    return r @ (np.square(s.scales.astype(np.float64))[:, :, None] * np.swapaxes(r, 1, 2))


def assert_same_gaussians(got, want, what: str, pos=2e-5, cov=2e-6, sh=2e-5) -> None:
    """Same centres, covariances (a quaternion and its axis-flipped twins are one Gaussian), colours, SH."""
    assert got.count == want.count, what
    assert np.abs(got.positions - want.positions).max() <= pos, what
    rel = np.abs(covariances(got) - covariances(want)).max(axis=(1, 2)) / np.square(want.scales.astype(np.float64)).max(1)
    assert rel.max() <= cov, f"{what}: covariance relative error {rel.max()}"
    assert np.abs(got.colors - want.colors).max() <= 2e-7 and np.abs(got.alphas - want.alphas).max() <= 1e-7, what
    assert got.sh.shape == want.sh.shape and (not got.sh.size or np.abs(got.sh - want.sh).max() <= sh), what


def make_bundle(folder: Path, degree: int = 2) -> dict:
    objects = [{"id": f"obj-{k}", "label": k, "layer": "layer-1", "splats": random_splats(80, degree, seed=10 + i, extent=0.5),
                "transform": {"translation": [0.5 * i, -1.2, -2.0 - i], "rotation": list(q), "scale": s},
                "support_plane": None, "shadow": (f"objects/obj-{k}-shadow-1.spz", random_splats(20, 0, seed=30 + i, extent=0.5))}
               for i, (k, q, s) in enumerate([("sofa", (0.0, 0.3826834, 0.0, 0.9238795), 1.0),
                                              ("lamp", (0.1031421, -0.5157106, 0.2062842, 0.8251370), 1.7), ("vase", (0, 0, 0, 1), 0.6)])]
    layers = [("background", random_splats(300, degree, seed=1), (5.0, 50.0)), ("near", random_splats(120, degree, seed=2), (1.0, 5.0))]
    manifest = write_layer_bundle(folder, "s-gltf", "a room", {}, layers, objects=objects)
    manifest["objects"][2]["visible"] = False  # hidden: not exported (as the merged formats)
    (folder / "scene.json").write_text(json.dumps(manifest))
    return manifest


def primitive(doc: dict, mesh: int = 0) -> dict:
    return doc["meshes"][mesh]["primitives"][0]


# ---------------------------------------------------------------- what the file holds (the spec's rules)

def test_the_file_follows_the_extension() -> None:
    s = random_splats(257, 3, seed=4)  # odd count: padding between views
    data = encode_glb([SplatNode("layer-0", s)])
    magic, version, length = struct.unpack_from("<III", data)
    assert (magic, version, length) == (0x46546C67, 2, len(data)) and len(data) % 4 == 0
    doc, binary = parse_glb(data)
    assert doc["extensionsUsed"] == [EXTENSION] and "extensionsRequired" not in doc  # points are the fallback
    prim = primitive(doc)
    assert prim["mode"] == 0
    assert prim["extensions"][EXTENSION] == {"kernel": "ellipse", "colorSpace": "srgb_rec709_display",
                                             "projection": "perspective", "sortingMethod": "cameraDistance"}
    want = {"POSITION": ("VEC3", 5126), "COLOR_0": ("VEC4", 5121), PREFIX + "SCALE": ("VEC3", 5126),
            PREFIX + "ROTATION": ("VEC4", 5126), PREFIX + "OPACITY": ("SCALAR", 5126),
            PREFIX + "SH_DEGREE_0_COEF_0": ("VEC3", 5126)}
    want.update({f"{PREFIX}SH_DEGREE_{d}_COEF_{c}": ("VEC3", 5126) for d in (1, 2, 3) for c in range(2 * d + 1)})
    attrs = prim["attributes"]
    assert set(attrs) == set(want)
    for name, (kind, component) in want.items():
        acc = doc["accessors"][attrs[name]]
        assert (acc["type"], acc["componentType"], acc["count"]) == (kind, component, 257), name

    def values(name: str) -> np.ndarray:
        acc = doc["accessors"][attrs[name]]
        view = doc["bufferViews"][acc["bufferView"]]
        dtype = "<f4" if acc["componentType"] == 5126 else "u1"
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc["type"]]
        return np.frombuffer(binary, dtype, acc["count"] * width, view["byteOffset"]).reshape(acc["count"], width)

    assert np.array_equal(values("POSITION"), s.positions)
    assert doc["accessors"][attrs["POSITION"]]["min"] == s.positions.min(0).tolist()
    assert np.array_equal(values(PREFIX + "SCALE"), s.scales)  # linear, not ln
    assert np.array_equal(values(PREFIX + "OPACITY")[:, 0], s.alphas)  # linear, not logit
    q = values(PREFIX + "ROTATION")
    assert np.allclose(np.linalg.norm(q, axis=1), 1, atol=1e-6) and np.allclose(q, s.rotations, atol=1e-6)  # x, y, z, w
    assert np.allclose(values(PREFIX + "SH_DEGREE_0_COEF_0") * SH_C0 + 0.5, s.colors, atol=1e-6)
    # band by band, m = -l..l; Strata's sh is the 3DGS order [N, 15, 3]: coefficient 1 + 3 + 2 is band 2, m = 0
    assert np.array_equal(values(f"{PREFIX}SH_DEGREE_1_COEF_0"), s.sh[:, 0])
    assert np.array_equal(values(f"{PREFIX}SH_DEGREE_2_COEF_2"), s.sh[:, 5])
    assert np.array_equal(values(f"{PREFIX}SH_DEGREE_3_COEF_6"), s.sh[:, 14])
    colour = values("COLOR_0") / 255.0  # the point-cloud fallback: linear colour, opacity in alpha
    assert np.abs(colour[:, :3] - srgb_to_linear(s.colors)).max() <= 0.5 / 255 + 1e-9
    assert np.abs(colour[:, 3] - s.alphas).max() <= 0.5 / 255 + 1e-9


def test_bundle_export_has_a_node_per_layer_object_and_shadow(tmp_path: Path) -> None:
    manifest = make_bundle(tmp_path)
    doc, nodes = decode_glb(export_bundle_glb(tmp_path))
    assert [n["name"] for n in doc["nodes"]] == ["layer-0", "layer-1", "obj-sofa", "obj-sofa-shadow", "obj-lamp", "obj-lamp-shadow"]
    assert doc["asset"]["extras"]["strata"] == {"scene_id": "s-gltf", "revision": 1, "prompt": "a room"}
    sofa = doc["nodes"][2]
    t = manifest["objects"][0]["transform"]
    assert np.allclose(sofa["translation"], t["translation"]) and np.allclose(sofa["rotation"], t["rotation"], atol=1e-7)
    assert sofa["scale"] == [1.0, 1.0, 1.0] and sofa["extras"]["strata"]["label"] == "sofa"
    assert doc["nodes"][4]["scale"] == [1.7, 1.7, 1.7]
    assert "translation" not in doc["nodes"][0] and "matrix" not in doc["nodes"][3]  # layers, shadows: world space
    # the object's own Gaussians stay in its frame (the node moves them), SH included
    from strata.bundle import read_splats
    assert_within(nodes[2].splats, read_splats(tmp_path / manifest["objects"][0]["file"]), EXACT, "sofa's local splats")
    hidden = decode_glb(export_bundle_glb(tmp_path, include_hidden=True))[0]
    assert "obj-vase" in [n["name"] for n in hidden["nodes"]]


@pytest.mark.parametrize("degree", [0, 1, 3])
def test_round_trip_through_our_importer_equals_the_bundle(tmp_path: Path, degree: int) -> None:
    make_bundle(tmp_path, degree)
    merged = world_splats(decode_glb(export_bundle_glb(tmp_path))[1])
    _, want = load_bundle_splats(tmp_path)  # the same order: layers, then each object and its shadow
    assert_within(merged, want, WORLD, f"glb round trip, SH degree {degree}")
    assert_same_gaussians(merged, want, "glb round trip")


def test_nested_nodes_compose_their_matrices() -> None:
    s = random_splats(60, 1, seed=8, extent=1.0)
    outer = {"translation": [1.0, 2.0, 3.0], "rotation": [0.0, 0.7071068, 0.0, 0.7071068], "scale": 2.0}
    inner = {"translation": [0.0, -1.0, 0.5], "rotation": [0.2, 0.1, -0.3, 0.927362], "scale": 0.5}
    data = bytearray(encode_glb([SplatNode.placed("child", s, inner, {})]))
    doc, binary = parse_glb(bytes(data))
    doc["nodes"] = [{"name": "parent", "children": [1], **SplatNode.placed("p", s, outer, {}).trs}, doc["nodes"][0]]
    doc["scenes"] = [{"nodes": [0]}]
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    glb = struct.pack("<III", 0x46546C67, 2, 28 + len(text) + len(binary)) + struct.pack("<II", len(text), 0x4E4F534A) + text \
        + struct.pack("<II", len(binary), 0x004E4942) + binary
    got = world_splats(decode_glb(glb)[1])
    want = object_to_world(object_to_world(s, inner), outer)
    assert_same_gaussians(got, want, "parent x child")


def _hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # xyzw, a [4] times b [N, 4]: the product written out
    ax, ay, az, aw = a
    bx, by, bz, bw = b.T
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], 1)


def test_placed_rotations_are_the_quaternion_product() -> None:
    """scipy's Rotation composition in object_to_world and node_to_world against the Hamilton product
    written out: the same quaternions, sign included (not only the same turn)."""
    s = random_splats(2000, 0, seed=12)
    rng = np.random.default_rng(5)
    for q in rng.normal(size=(4, 4)):
        q /= np.linalg.norm(q)
        want = _hamilton(q, s.rotations.astype(np.float64))
        t = {"translation": [0.0, 0.0, 0.0], "rotation": q.tolist(), "scale": 0.7}
        assert np.abs(object_to_world(s, t).rotations - want).max() < 2e-7
        m = np.eye(4)
        m[:3, :3] = 0.7 * quaternion_to_matrix(q[None])[0]
        node_q = Rotation.from_matrix(m[:3, :3] / 0.7).as_quat()  # a matrix gives the turn up to sign: scipy's choice
        assert np.abs(node_to_world(SplatNode("n", s, m)).rotations - _hamilton(node_q, s.rotations.astype(np.float64))).max() < 2e-7


def test_uniform_fast_path_matches_the_covariance_reference() -> None:
    """The quaternion path (uniform scale) against the general one: A Sigma A^T, decomposed again."""
    s = random_splats(400, 2, seed=9, extent=2.0)
    node = SplatNode.placed("n", s, {"translation": [0.3, -0.2, 1.0], "rotation": [0.3, -0.4, 0.1, 0.86], "scale": 1.3}, {})
    assert_same_gaussians(node_to_world(node), _world_by_covariance(node), "uniform vs covariance")
    # a stretched node: the covariance path is exact, checked against the matrix product itself
    m = np.diag([2.0, 0.5, 1.0, 1.0])
    m[:3, :3] = m[:3, :3] @ quaternion_to_matrix(np.array([[0.1, 0.2, 0.3, 0.9]]))[0]
    got = node_to_world(SplatNode("stretched", s, m))
    want = m[:3, :3] @ covariances(s) @ m[:3, :3].T
    assert np.abs(covariances(got) - want).max() / want.max() < 1e-6


def test_bundle_info_and_convert_read_glb(tmp_path: Path) -> None:
    s = random_splats(100, 1, seed=12)
    data = encode_splats(s, "glb")
    assert_within(decode_splats(data, "x.glb"), s, WORLD, "glb via io")
    write_splats(tmp_path / "x.glb", s)
    from strata.cli import main
    assert main(["bundle", "convert", str(tmp_path / "x.glb"), str(tmp_path / "x.ply")]) == 0
    assert decode_splats((tmp_path / "x.ply").read_bytes(), "x.ply").count == 100


def test_export_command(tmp_path: Path, capsys) -> None:
    from strata.cli import main

    make_bundle(tmp_path / "scene")
    assert main(["export", str(tmp_path / "scene")]) == 0
    out = tmp_path / "scene" / "s-gltf.glb"
    assert out.is_file() and "revision 1" in capsys.readouterr().out
    assert main(["export", str(tmp_path / "scene"), "--format", "ply", "--out", str(tmp_path / "m.ply")]) == 0
    assert decode_splats((tmp_path / "m.ply").read_bytes(), "m.ply").count == world_splats(decode_glb(out.read_bytes())[1]).count
    assert main(["export", str(tmp_path / "nothing")]) == 2


# ---------------------------------------------------------------- bad input names the field

def _with(doc_change, s=None) -> bytes:
    data = encode_glb([SplatNode("n", s or random_splats(10, 1, seed=3))])
    doc, binary = parse_glb(data)
    doc_change(doc)
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    return struct.pack("<III", 0x46546C67, 2, 28 + len(text) + len(binary)) + struct.pack("<II", len(text), 0x4E4F534A) + text \
        + struct.pack("<II", len(binary), 0x004E4942) + binary


def _attr(doc, name):
    return doc["accessors"][primitive(doc)["attributes"][name]]


@pytest.mark.parametrize("change,field", [
    (lambda d: primitive(d)["attributes"].pop(PREFIX + "SCALE"), "meshes[0].primitives[0].attributes"),
    (lambda d: primitive(d).update(mode=4), "meshes[0].primitives[0].mode"),
    (lambda d: primitive(d)["extensions"][EXTENSION].update(kernel="cube"), f"extensions.{EXTENSION}.kernel"),
    (lambda d: primitive(d)["extensions"][EXTENSION].update(colorSpace="lin_rec709_display"), "colorSpace"),
    (lambda d: primitive(d)["attributes"].pop(PREFIX + "SH_DEGREE_1_COEF_1"), "SH_DEGREE_1_COEF_1"),
    (lambda d: _attr(d, PREFIX + "OPACITY").update(type="VEC2"), PREFIX + "OPACITY"),
    (lambda d: _attr(d, PREFIX + "ROTATION").update(componentType=5121), PREFIX + "ROTATION"),
    (lambda d: _attr(d, PREFIX + "SCALE").update(count=11), "accessors[2]"),
    (lambda d: _attr(d, "POSITION").update(sparse={}), "sparse"),
    (lambda d: d["meshes"][0]["primitives"][0].pop("extensions"), "meshes"),
    (lambda d: d["asset"].update(version="1.0"), "asset.version"),
])
def test_bad_files_name_the_field(change, field) -> None:
    with pytest.raises(BundleFormatError) as err:
        decode_glb(_with(change))
    assert field in err.value.field, err.value


def test_bad_containers_are_rejected() -> None:
    good = encode_glb([SplatNode("n", random_splats(10, 0, seed=3))])
    for data, field in [(b"glTF", "header"), (b"PK\3\4" + good[4:], "header.magic"),
                        (good[:4] + struct.pack("<I", 1) + good[8:], "header.version"), (good[:-40], "header.length")]:
        with pytest.raises(BundleFormatError) as err:
            decode_glb(data)
        assert err.value.field == field
    bad_opacity = random_splats(10, 0, seed=3)
    bad = encode_glb([SplatNode("n", bad_opacity)])
    doc, binary = parse_glb(bad)
    view = doc["bufferViews"][_attr(doc, PREFIX + "OPACITY")["bufferView"]]
    patched = bytearray(bad)
    patched[len(bad) - len(binary) + view["byteOffset"]: len(bad) - len(binary) + view["byteOffset"] + 4] = struct.pack("<f", 1.5)
    with pytest.raises(BundleFormatError, match="opacity outside"):
        decode_glb(bytes(patched))


# ---------------------------------------------------------------- independent checks

def _node_tool(name: str) -> Path:
    path = REPO / "node_modules" / name
    if not path.exists():
        pytest.fail(f"node_modules/{name} is missing: run `npm ci` (make test does)")
    return path


def validate(paths: list[Path]) -> list[dict]:
    _node_tool("gltf-validator")
    out = subprocess.run(["node", str(REPO / "tests" / "gltf_validate.mjs"), *map(str, paths)], check=True,
                         capture_output=True, text=True, timeout=300)
    return [json.loads(line) for line in out.stdout.splitlines()]


@pytest.mark.node
def test_khronos_validator_finds_nothing_but_the_new_semantics(tmp_path: Path) -> None:
    """glTF-Validator 2.0.0-dev.3.10 predates the extension: it reports its namespaced attribute names
    ('KHR_gaussian_splatting:SCALE', ...) as invalid semantics and cannot check the extension itself.
    Everything else -- container, buffers, views, alignment, accessor bounds, node TRS, COLOR_0 -- it checks."""
    make_bundle(tmp_path / "scene", degree=3)
    (tmp_path / "scene.glb").write_bytes(export_bundle_glb(tmp_path / "scene"))
    data = bytearray((tmp_path / "scene.glb").read_bytes())  # and one with a wrong POSITION max: it must notice
    doc, binary = parse_glb(bytes(data))
    start = data.index(b'"max":[') + len(b'"max":[')
    data[start:start + 1] = b"9" if data[start:start + 1] != b"9" else b"8"
    (tmp_path / "broken.glb").write_bytes(bytes(data))
    good, broken = validate([tmp_path / "scene.glb", tmp_path / "broken.glb"])
    assert good["validatorVersion"] == "2.0.0-dev.3.10"
    messages = good["issues"]["messages"]
    unexpected = [m for m in messages if not (
        (m["code"] == "MESH_PRIMITIVE_INVALID_ATTRIBUTE" and m["pointer"].split("/attributes/")[-1].startswith(PREFIX))
        or (m["code"] == "UNSUPPORTED_EXTENSION" and m["severity"] == 2))]
    assert not unexpected, unexpected
    namespaced = sum(k.startswith(PREFIX) for m in doc["meshes"] for k in m["primitives"][0]["attributes"])
    assert namespaced == 4 * (4 + 15) + 2 * 4  # layers and objects at degree 3, the two shadows at 0
    assert good["issues"]["numErrors"] == namespaced and good["issues"]["numWarnings"] == 0
    assert any(m["code"] == "ACCESSOR_MAX_MISMATCH" for m in broken["issues"]["messages"])


@pytest.mark.node
@pytest.mark.parametrize("degree", [0, 3])
def test_splat_transform_glb_reads_back(splat_transform: Path, tmp_path: Path, degree: int) -> None:
    """PlayCanvas splat-transform 2.7.1 writes the same attribute set from a PLY. It maps the 3DGS
    (RDF) frame to glTF by a half turn about Z, so in Strata's RUB its scene is ours turned 180 degrees
    about +Y: positions, covariances and SH (turned by our least-squares SH rotation) must agree."""
    s = random_splats(1500, degree, seed=40 + degree, extent=8.0)
    write_splats(tmp_path / "ours.ply", s)
    subprocess.run([str(splat_transform), "-q", "-w", str(tmp_path / "ours.ply"), str(tmp_path / "theirs.glb")],
                   check=True, capture_output=True, timeout=120)
    theirs = world_splats(decode_glb((tmp_path / "theirs.glb").read_bytes())[1])
    turned = object_to_world(s, {"translation": [0, 0, 0], "rotation": [0.0, 1.0, 0.0, 0.0], "scale": 1.0})
    assert_same_gaussians(theirs, turned, "splat-transform glb", pos=1e-5, cov=2e-6, sh=1e-5)
