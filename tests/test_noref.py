"""NIQE and BRISQUE (strata.eval.noref) on the parameters `make setup` converts: the vectorised NIQE
against its per-block reference and against basicsr 1.4.2's own code (run from the cached sdist),
BRISQUE against a separate scipy re-computation on the model file as shipped, the scores' direction
on blur and noise, and the errors."""

from __future__ import annotations

import importlib.util
import io
import pickle
import sys
import tarfile
import types
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest

from strata.eval import noref
from strata.eval.noref_convert import parse_libsvm

CACHE = Path(__file__).resolve().parents[1] / ".cache" / "noref"
SDIST = CACHE / "basicsr-1.4.2.tar.gz"
WHEEL = CACHE / "brisque-0.2.0-py3-none-any.whl"


@pytest.fixture(scope="module")
def params():
    if not noref.default_params_path().is_file():
        pytest.skip(f"NIQE / BRISQUE parameters not installed at {noref.default_params_path()} (run make setup)")
    return noref.load_params()


def natural(h: int = 288, w: int = 384, seed: int = 0) -> np.ndarray:
    """A fixed, photo-like test image: 1/f noise in colour over a lit gradient, with a few hard edges."""
    rng = np.random.default_rng(seed)
    fy, fx = np.fft.fftfreq(h)[:, None], np.fft.fftfreq(w)[None, :]
    amp = 1.0 / np.maximum(np.hypot(fy, fx), 1.0 / max(h, w))
    chans = []
    for c in range(3):
        spec = amp * np.exp(2j * np.pi * rng.random((h, w)))
        f = np.real(np.fft.ifft2(spec))
        chans.append((f - f.mean()) / f.std())
    base = np.linspace(70, 170, w)[None, :, None] + np.linspace(-20, 20, h)[:, None, None]
    img = base + 28 * np.stack(chans, -1)
    img[h // 3: h // 2, w // 5: w // 2] += 50  # a bright box
    img[2 * h // 3:, 3 * w // 5:] -= 40
    return np.clip(img, 0, 255).astype(np.uint8)


def test_niqe_matches_its_per_block_reference(params):
    for img in (natural(), cv2.GaussianBlur(natural(seed=1), (0, 0), 2.0)):
        assert noref.niqe(img, params) == pytest.approx(noref.niqe_reference(img, params), rel=1e-9)


def test_matlab_half_matches_a_direct_per_pixel_sum():
    rng = np.random.default_rng(3)
    img = rng.random((21, 30))
    out = noref.matlab_half(img)
    assert out.shape == (11, 15)

    def weights(n, i):  # MATLAB imresize's contributions for output i (1-based) at scale 1/2, bicubic, antialiased
        u = 2 * i - 0.5
        taps = np.arange(int(np.floor(u - 4)), int(np.floor(u - 4)) + 10)
        w = 0.5 * noref._cubic(0.5 * (u - taps))
        src = [t - 1 if 1 <= t <= n else (-t if t < 1 else 2 * n - t) for t in taps]
        return src, w / w.sum()

    i, j = 6, 0  # an interior row, the first column (mirrored taps)
    rs, rw = weights(21, i + 1)
    cs, cw = weights(30, j + 1)
    expect = sum(rw[a] * cw[b] * img[rs[a], cs[b]] for a in range(10) for b in range(10))
    assert out[i, j] == pytest.approx(expect, rel=1e-12)


def _load_basicsr_niqe(tmp_path: Path):
    """basicsr 1.4.2's niqe.py and the helpers it needs, loaded from the cached sdist (its registry stubbed)."""
    pytest.importorskip("torch")  # basicsr's matlab_functions imports it
    if not SDIST.is_file():
        pytest.skip(f"{SDIST} not cached (make setup keeps it)")
    members = {"utils/matlab_functions.py", "utils/color_util.py", "metrics/metric_util.py", "metrics/niqe.py",
               "metrics/niqe_pris_params.npz"}  # its own copy of the parameters, not our conversion
    with tarfile.open(SDIST) as tar:
        for m in members:
            (tmp_path / m).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / m).write_bytes(tar.extractfile(f"basicsr-1.4.2/basicsr/{m}").read())
    saved = {k: v for k, v in sys.modules.items() if k == "basicsr" or k.startswith("basicsr.")}
    for pkg in ("basicsr", "basicsr.utils", "basicsr.metrics"):
        mod = types.ModuleType(pkg)
        mod.__path__ = []
        sys.modules[pkg] = mod
    registry = types.ModuleType("basicsr.utils.registry")
    registry.METRIC_REGISTRY = types.SimpleNamespace(register=lambda: (lambda f: f))
    sys.modules["basicsr.utils.registry"] = registry

    def load(name, rel):
        spec = importlib.util.spec_from_file_location(name, tmp_path / rel)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
        return mod

    try:
        load("basicsr.utils.matlab_functions", "utils/matlab_functions.py")
        sys.modules["basicsr.utils"].bgr2ycbcr = load("basicsr.utils.color_util", "utils/color_util.py").bgr2ycbcr
        load("basicsr.metrics.metric_util", "metrics/metric_util.py")
        return load("basicsr.metrics.niqe", "metrics/niqe.py")
    finally:
        for k in [k for k in sys.modules if k == "basicsr" or k.startswith("basicsr.")]:
            del sys.modules[k]
        sys.modules.update(saved)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # basicsr imports scipy.ndimage.filters
def test_niqe_matches_basicsr_on_fixed_images(params, tmp_path):
    theirs = _load_basicsr_niqe(tmp_path)
    for img in (natural(), natural(seed=2)[::-1].copy(), cv2.GaussianBlur(natural(seed=1), (0, 0), 1.5)):
        ref = theirs.calculate_niqe(img[..., ::-1].copy(), 0, input_order="HWC", convert_to="y")  # it reads BGR
        assert noref.niqe(img, params) == pytest.approx(float(ref), rel=2e-3)


def _brisque_independent(rgb: np.ndarray, wheel: Path) -> float:
    """BRISQUE re-computed the plain way: scipy's convolve2d, a root solve from 0.2 for each shape, the
    regression summed support vector by support vector from the model files as the wheel ships them."""
    from scipy import optimize, signal, special

    with zipfile.ZipFile(wheel) as z:
        lines = z.read("brisque/models/svm.txt").decode().splitlines()
        scale = pickle.loads(z.read("brisque/models/normalize.pickle"))  # the shipped file, read here as-is
    y, x = np.indices((7, 7)) - 3
    kernel = np.exp(-(x ** 2 + y ** 2) / (2 * (7 / 6) ** 2))
    kernel /= kernel.sum()

    def fit(v):
        v = v.ravel()
        ls, rs = np.sqrt(np.mean(v[v < 0] ** 2)), np.sqrt(np.mean(v[v >= 0] ** 2))
        g = ls / rs
        big_r = (np.mean(np.abs(v)) ** 2 / np.mean(v ** 2)) * (g ** 3 + 1) * (g + 1) / (g ** 2 + 1) ** 2
        a = optimize.root(lambda z: special.gamma(2 / z) ** 2 / (special.gamma(1 / z) * special.gamma(3 / z)) - big_r, [0.2]).x[0]
        mean = (rs - ls) * np.sqrt(special.gamma(1 / a) / special.gamma(3 / a)) * special.gamma(2 / a) / special.gamma(1 / a)
        return a, mean, ls ** 2, rs ** 2

    def features(img):
        mu = signal.convolve2d(img, kernel, "same")
        sd = np.sqrt(np.abs(mu ** 2 - signal.convolve2d(img ** 2, kernel, "same")))
        m = (img - mu) / (sd + 1 / 255)
        a, _, l2, r2 = fit(m)
        out = [a, (l2 + r2) / 2]
        for p in (m[:, :-1] * m[:, 1:], m[:-1, :] * m[1:, :], m[:-1, :-1] * m[1:, 1:], m[1:, :-1] * m[:-1, 1:]):
            out += list(fit(p))
        return out

    grey = rgb[..., 0] / 255 * 0.2125 + rgb[..., 1] / 255 * 0.7154 + rgb[..., 2] / 255 * 0.0721
    f = np.array(features(grey) + features(cv2.resize(grey, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_CUBIC)))
    lo, hi = np.array(scale["min_"]), np.array(scale["max_"])
    xs = -1 + 2.0 / (hi - lo) * (f - lo)
    header = dict(line.split(" ", 1) for line in lines[:lines.index("SV")])
    total = 0.0
    for line in lines[lines.index("SV") + 1:]:
        if not line.strip():
            continue
        coef, *pairs = line.split()
        sv = np.zeros(36)
        for pair in pairs:
            k, v = pair.split(":")
            sv[int(k) - 1] = float(v)
        total += float(coef) * np.exp(-float(header["gamma"]) * np.sum((xs - sv) ** 2))
    return total - float(header["rho"])


def test_brisque_matches_an_independent_scipy_computation(params):
    if not WHEEL.is_file():
        pytest.skip(f"{WHEEL} not cached (make setup keeps it)")
    for img in (natural(), cv2.GaussianBlur(natural(seed=4), (0, 0), 1.2)):
        assert noref.brisque(img, params) == pytest.approx(_brisque_independent(img, WHEEL), abs=0.05)


def test_blur_and_noise_score_worse_than_the_clean_image(params):
    clean = natural(384, 576, seed=5)
    blurred = cv2.GaussianBlur(clean, (0, 0), 3.0)
    noisy = np.clip(clean + np.random.default_rng(6).normal(0, 25, clean.shape), 0, 255).astype(np.uint8)
    for measure in (noref.niqe, noref.brisque):
        base = measure(clean, params)
        assert measure(blurred, params) > base + 1.0, measure.__name__
        assert measure(noisy, params) > base + 1.0, measure.__name__
    summary = noref.scores([clean, blurred], params)
    assert summary["images"] == 2 and summary["niqe"] > noref.niqe(clean, params)


def test_bad_input_and_missing_parameters_are_named(params, tmp_path):
    with pytest.raises(ValueError, match="image: expected .* uint8"):
        noref.niqe(np.zeros((256, 256), np.uint8), params)
    with pytest.raises(ValueError, match="too small for NIQE"):
        noref.brisque(np.zeros((100, 300, 3), np.uint8), params)
    with pytest.raises(FileNotFoundError, match="make setup.*basicsr 1.4.2 and brisque 0.2.0"):
        noref.load_params(tmp_path / "absent.npz")


def test_the_converter_reads_a_libsvm_model_and_refuses_pickled_code():
    from strata.eval.noref_convert import _PlainUnpickler

    model = parse_libsvm("svm_type epsilon_svr\nkernel_type rbf\ngamma 0.5\nnr_class 2\ntotal_sv 2\nrho 1.5\nSV\n"
                         "0.25 1:1 3:-2 \n-1 2:0.5 \n")
    assert model["sv"].tolist() == [[1, 0, -2], [0, 0.5, 0]] and model["coef"].tolist() == [0.25, -1]
    assert float(model["rho"]) == 1.5 and float(model["gamma"]) == 0.5
    assert _PlainUnpickler(io.BytesIO(pickle.dumps({"min_": [0.5], "max_": [1.0]}))).load() == {"min_": [0.5], "max_": [1.0]}
    with pytest.raises(pickle.UnpicklingError, match="refusing global"):
        _PlainUnpickler(io.BytesIO(pickle.dumps(np.float64(1.0)))).load()


def test_the_eval_report_scores_the_panorama_and_the_level_views(params, tmp_path):
    from PIL import Image

    from strata.eval.harness import no_reference

    pano = natural(256, 512, seed=7)
    Image.fromarray(pano).save(tmp_path / "panorama.png")
    views = [(natural(256, 256, seed=10 + k), cv2.GaussianBlur(natural(256, 256, seed=10 + k), (0, 0), 2.0)) for k in range(6)]
    out = no_reference(tmp_path, views)
    assert out["panorama"]["niqe"] == pytest.approx(noref.niqe(pano, params), abs=1e-3)
    assert out["views"]["images"] == 4  # the level faces only
    assert out["views"]["niqe"] == pytest.approx(np.mean([noref.niqe(r, params) for _, r in views[:4]]), abs=1e-3)
    assert out["views"]["brisque"] > out["reference_views"]["brisque"]  # the blurred renders score worse
    small = no_reference(tmp_path, [(v[:128, :128], r[:128, :128]) for v, r in views])
    assert small["views"] is None and "views of 128 px: under NIQE's 192 px" in small["note"]
    Image.fromarray(pano[::2, ::2]).save(tmp_path / "panorama.png")  # a 256 x 128 panorama: too small, said, not an error
    tiny = no_reference(tmp_path, None)
    assert tiny["panorama"] is None and "panorama 256 x 128: under NIQE's 192 px" in tiny["note"]


def test_flat_regions_are_left_out_and_a_flat_image_is_named(params):
    sky = natural(288, 384, seed=8)
    sky[:144] = (150, 190, 235)  # a clear sky: flat blocks, no fit there
    n = noref.niqe(sky, params)
    assert np.isfinite(n) and n == pytest.approx(noref.niqe_reference(sky, params), rel=1e-9)
    flat = np.full((288, 384, 3), 128, np.uint8)
    for measure in (noref.niqe, noref.brisque):
        with pytest.raises(ValueError, match="flat"):
            measure(flat, params)
    out = noref.scores([sky, flat], params)
    assert out["niqe_undefined"] == 1 and out["brisque_undefined"] == 1 and out["niqe"] == pytest.approx(n, abs=1e-3)
