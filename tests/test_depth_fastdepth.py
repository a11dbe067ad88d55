"""FastDepth (installed by `make setup`) through the ONNX depth backend: the real graph, the preset, the
missing-model error, and the backend's per-view output against a plain onnxruntime call."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from strata.backends.onnx.depth import FASTDEPTH_FILE, OnnxDepthModel, fastdepth_config, fastdepth_model_path
from strata.backends.onnx.session import ModelError
from strata.pipeline.depth import DepthConfig, DepthError, depth_preset, estimate_depth, tangent_view_set

PANORAMAS = Path(__file__).resolve().parents[2] / "shared" / "panoramas"
BEDROOM = PANORAMAS / "indoor-master-bedroom.png"

installed = pytest.mark.skipif(not fastdepth_model_path().is_file(),
                               reason=f"FastDepth not installed at {fastdepth_model_path()} (run make setup)")


def panorama(path: Path, width: int) -> np.ndarray:
    if not path.is_file():
        pytest.skip(f"{path} not found (the shared panoramas)")
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB").resize((width, width // 2), Image.LANCZOS))


@installed
def test_the_installed_graph_is_fastdepth_with_the_documented_interface():
    model = OnnxDepthModel(fastdepth_config())
    spec = model.session.get_inputs()[0]
    assert spec.name == model.input == "0"  # read from the graph, not assumed
    assert list(spec.shape) == [1, 3, 224, 224]
    assert model.graph_batch == 1 and model.batch == 1  # fixed batch: the preset's batch 8 is capped
    assert model.input_size == 224


@installed
def test_fastdepth_on_a_real_indoor_panorama_gives_finite_positive_room_scale_depth():
    rgb = panorama(BEDROOM, 512)
    result = estimate_depth(rgb, depth_preset("fastdepth"))
    d = result.depth
    assert result.backend == "onnx"
    assert d.shape == (256, 512) and d.dtype == np.float32
    assert np.isfinite(d).all() and (d > 0).all()
    # a bedroom seen from its middle: most of it within a few metres, not the sky dome
    assert 0.5 < float(np.median(d)) < 10.0
    assert np.mean(d < 20.0) > 0.9


@installed
def test_raw_views_are_metric_depth_in_the_nyu_range():
    rgb = panorama(BEDROOM, 512)
    model = OnnxDepthModel(fastdepth_config())
    from strata.ops.tangent import TangentView, erp_to_view

    views = np.stack([erp_to_view(rgb, TangentView(yaw, 0, 65.0), 160) for yaw in (0, 90, 180, -90)])
    raw = model.raw_predictions(views)
    assert raw.shape == (4, 224, 224)
    assert 0.8 < float(np.median(raw)) < 6.0  # metres; NYUv2 rooms are 1-4 m deep
    disp = model.predict_disparity(views)
    assert disp.shape == (4, 160, 160) and np.isfinite(disp).all() and (disp > 0).all()


@installed
def test_the_backend_equals_a_plain_onnxruntime_call_on_one_view():
    """Slow reference: resize, scale to 0..1, NCHW, run, floor, invert, resize back -- by hand."""
    import cv2
    import onnxruntime as ort

    from strata.ops.tangent import erp_to_view

    rgb = panorama(BEDROOM, 512)
    view = tangent_view_set(100.0)[0]
    image = erp_to_view(rgb, view, 128)
    session = ort.InferenceSession(str(fastdepth_model_path()), providers=["CPUExecutionProvider"])
    x = cv2.resize(image, (224, 224), interpolation=cv2.INTER_LINEAR).astype(np.float32) / 255.0
    (depth,) = session.run(None, {session.get_inputs()[0].name: x.transpose(2, 0, 1)[None]})
    expected = cv2.resize(1.0 / np.maximum(depth[0, 0], 0.05), (128, 128), interpolation=cv2.INTER_AREA)
    got = OnnxDepthModel(fastdepth_config()).predict_disparity(image[None])[0]
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-5)


@installed
def test_a_short_last_chunk_of_a_fixed_batch_is_padded_not_refused():
    model = OnnxDepthModel(replace(fastdepth_config(), batch=1))
    views = np.random.default_rng(0).integers(0, 255, (3, 96, 96, 3), dtype=np.uint8)
    one_by_one = np.stack([model.raw_predictions(v[None])[0] for v in views])
    np.testing.assert_array_equal(model.raw_predictions(views), one_by_one)


def test_a_missing_fastdepth_says_run_make_setup(tmp_path):
    missing = tmp_path / FASTDEPTH_FILE
    with pytest.raises(ModelError) as err:
        OnnxDepthModel(fastdepth_config(missing))
    assert err.value.field == "depth.onnx.model"
    assert "make setup" in str(err.value) and str(missing) in str(err.value)
    config = replace(DepthConfig(), backend="onnx", onnx=fastdepth_config(missing))
    with pytest.raises(DepthError) as err:
        config.validate()  # the stage refuses before any work
    assert err.value.field == "depth.onnx.model" and "make setup" in str(err.value)


def test_an_unknown_preset_names_the_choices():
    with pytest.raises(DepthError) as err:
        depth_preset("midas")
    assert "geometric" in str(err.value) and "fastdepth" in str(err.value)


@installed
def test_the_preset_is_the_onnx_backend_with_fastdepths_input_spec():
    c = depth_preset("fastdepth")
    assert c.backend == "onnx" and c.anchor == "prior"
    assert Path(c.onnx.model) == fastdepth_model_path()
    assert (c.onnx.input_size, c.onnx.output, c.onnx.mean, c.onnx.std) == (224, "depth", (0.0,) * 3, (1.0,) * 3)
    assert depth_preset("geometric").backend == "geometric"


@pytest.mark.parametrize("fov", [45.0, 55.0, 60.0, 65.0, 80.0, 90.0, 100.0, 120.0])
def test_view_sets_cover_the_sphere_with_overlaps(fov):
    from strata.ops.tangent import blend_weight, erp_footprint

    views = tangent_view_set(fov)
    assert len(views) == 6 if fov > 90 else len(views) > 6
    w, h = 256, 128
    weights = np.stack([blend_weight(erp_footprint(v, 64, w, h)) for v in views])
    assert weights.max(0).min() > 0.5  # every pixel well inside some view, poles and seam included
    # the joint scale / shift solve needs the views chained by overlaps: every view meets two others,
    # and the overlap graph is connected (else a group of views could drift apart without the prior)
    inside = (weights > 0).reshape(len(views), -1).astype(np.int32)
    meets = (inside @ inside.T) >= 50
    np.fill_diagonal(meets, False)
    assert (meets.sum(1) >= 2).all()
    reached = {0}
    while True:
        more = reached | {j for i in reached for j in np.flatnonzero(meets[i])}
        if more == reached:
            break
        reached = more
    assert reached == set(range(len(views)))


def test_view_fov_outside_the_range_names_the_field():
    for fov in (30.0, 150.0):
        with pytest.raises(DepthError) as err:
            DepthConfig(view_fov=fov).validate()
        assert err.value.field == "depth.view_fov"


# --- the preset wired into the CLI and the server ------------------------------------------------

def test_cli_layers_refuses_an_unknown_depth_preset_before_any_work(tmp_path, capsys):
    from strata.cli import main

    Image.fromarray(np.zeros((64, 128, 3), np.uint8)).save(tmp_path / "panorama.png")
    assert main(["layers", str(tmp_path), "--depth", "midas"]) == 2
    assert "unknown preset 'midas'" in capsys.readouterr().err
    assert not (tmp_path / "layers").exists()


def test_cli_generate_with_a_missing_fastdepth_fails_at_once(tmp_path, capsys, monkeypatch):
    import strata.backends.onnx.depth as onnx_depth
    from strata.cli import main

    monkeypatch.setattr(onnx_depth, "fastdepth_model_path", lambda: tmp_path / "nowhere" / FASTDEPTH_FILE)
    assert main(["generate", "--prompt", "a kitchen", "--width", "64", "--depth", "fastdepth", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "depth.onnx.model" in err and "make setup" in err
    assert not (tmp_path / "s").exists()  # refused before the panorama


@installed
def test_cli_layers_runs_with_fastdepth(tmp_path, capsys):
    from strata.cli import main

    Image.fromarray(panorama(BEDROOM, 256)).save(tmp_path / "panorama.png")
    assert main(["layers", str(tmp_path), "--depth", "fastdepth", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["count"] >= 1
    manifest = json.loads((tmp_path / "layers" / "layers.json").read_text())
    assert manifest["backends"]["depth"] == "onnx"
    assert manifest["config"]["depth"]["onnx"]["model"] == str(fastdepth_model_path())


@installed
def test_a_server_job_uses_the_servers_depth_preset(tmp_path, monkeypatch):
    """The job entry point, in this process (its parent-death guard stubbed): ServerConfig.depth reaches the stage."""
    import multiprocessing as mp

    from strata.api import jobs

    monkeypatch.setattr(jobs, "_die_with_parent", lambda pid: None)
    ours, theirs = mp.Pipe()
    spec = jobs.GenerateSpec("j1", "s1", "a kitchen with a table", 3, 128, "procedural", str(tmp_path / "s1"), depth="fastdepth")
    jobs.run_generate(spec, theirs)
    messages = []
    while ours.poll(1):
        try:
            messages.append(ours.recv())
        except EOFError:  # the job closed its end
            break
    assert messages[-1][0] == "done", messages[-1]
    manifest = json.loads((tmp_path / "s1" / "layers" / "layers.json").read_text())
    assert manifest["backends"]["depth"] == "onnx"
    assert manifest["config"]["depth"]["view_fov"] == depth_preset("fastdepth").view_fov


async def test_the_server_reports_its_depth_preset(aiohttp_client, tmp_path):
    from strata.api.app import create_app
    from strata.api.config import ServerConfig

    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path, depth="fastdepth")))
    assert (await (await client.get("/api/backends")).json())["depth"] == "fastdepth"
    client = await aiohttp_client(create_app(ServerConfig(data_dir=tmp_path / "b")))
    assert (await (await client.get("/api/backends")).json())["depth"] == "geometric"


def test_scale_anchor_keeps_the_networks_shape_and_takes_one_scale_from_the_prior(tmp_path):
    from test_layered_ops import room_depth, tiny_depth_model

    from strata.backends.onnx.depth import OnnxDepthConfig
    from strata.ops import depth_prior

    model = tmp_path / "depth.onnx"
    tiny_depth_model(model)
    depth = room_depth(256, 128)
    grey = np.clip(255 * (0.4 / depth), 0, 255).astype(np.uint8)
    rgb = np.repeat(grey[..., None], 3, axis=2)
    base = DepthConfig(backend="onnx", view_size=64, onnx=OnnxDepthConfig(model=str(model), input_size=32, mean=(0, 0, 0), std=(1, 1, 1)))
    relative = estimate_depth(rgb, replace(base, anchor="none"))
    scaled = estimate_depth(rgb, replace(base, anchor="scale"))
    prior = depth_prior.estimate_prior_depth(rgb, base.prior)
    off_sky = (scaled.classes != depth_prior.SKY) & (scaled.depth < 0.9 * base.prior.max_distance)
    ratio = scaled.depth[off_sky] / relative.depth[off_sky]
    assert np.ptp(ratio) < 1e-3 * np.median(ratio)  # one global factor: the network's shape is untouched
    assert abs(np.median(prior.depth[off_sky] / scaled.depth[off_sky]) - 1.0) < 0.05  # the prior's metric size
    sky = scaled.classes == depth_prior.SKY
    np.testing.assert_allclose(scaled.depth[sky], np.clip(prior.depth[sky], 0.05, None), rtol=1e-5)
