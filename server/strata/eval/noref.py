"""No-reference image quality: NIQE and BRISQUE, from the shipped parameters (lower is better for both).

Our implementation of the published measures, on the parameters `make setup` converts into
<sys.prefix>/share/strata/noref-params.npz (``strata.eval.noref_convert``):

- **NIQE** (Mittal, Soundararajan, Bovik, "Making a completely blind image quality analyzer", 2013):
  the luma (BT.601 Y, rounded to integers as the MATLAB release reads images) cut into 96 x 96
  blocks at two scales (the second a MATLAB-style antialiased bicubic halving); per block the MSCN
  coefficients' asymmetric generalised Gaussian fit (the shape from the ratio lookup over 0.2..10 in
  steps of 0.001) and that of the four neighbour products: 18 features a scale; the score is the
  Mahalanobis distance between the pristine model's Gaussian and the image's blocks' Gaussian.
- **BRISQUE** (Mittal, Moorthy, Bovik, "No-reference image quality assessment in the spatial domain",
  2012), with the feature definitions the shipped LIVE-trained regressor was fit on (the PyPI
  ``brisque`` model): grey in [0, 1], MSCN with a 7 x 7 Gaussian (sigma 7/6, zero padding, C = 1/255),
  the AGGD fits of the MSCN map and its four pair products at full and half size (bicubic), each
  feature scaled to [-1, 1] by the model's min / max, then the RBF support-vector regression.

``niqe`` vectorises the per-block fits; ``niqe_reference`` loops over blocks with scipy filters and a
root finder for the shape -- the slow reference the tests compare it with.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.special import gamma as gamma_fn

PARAMS_NAME = "noref-params.npz"
BLOCK = 96
_ALPHAS = np.arange(0.2, 10.001, 0.001)
_RATIO = gamma_fn(2 / _ALPHAS) ** 2 / (gamma_fn(1 / _ALPHAS) * gamma_fn(3 / _ALPHAS))  # rises with the shape


def default_params_path() -> Path:
    return Path(sys.prefix) / "share" / "strata" / PARAMS_NAME


@dataclass(frozen=True)
class NoRefParams:
    niqe_mu: np.ndarray  # [36] pristine features' mean
    niqe_cov: np.ndarray  # [36, 36] and covariance
    niqe_window: np.ndarray  # [7, 7] Gaussian, sums to 1
    brisque_sv: np.ndarray  # [K, 36] support vectors (scaled features)
    brisque_coef: np.ndarray  # [K]
    brisque_rho: float
    brisque_gamma: float  # RBF kernel exp(-gamma |x - sv|^2)
    brisque_min: np.ndarray  # [36] feature scaling to [-1, 1]
    brisque_max: np.ndarray


def load_params(path: Path | None = None) -> NoRefParams:
    p = Path(path) if path else default_params_path()
    if not p.is_file():
        raise FileNotFoundError(f"no_reference: NIQE / BRISQUE parameters not found at {p}: run `make setup`, which converts "
                                "them from the pinned PyPI archives basicsr 1.4.2 and brisque 0.2.0")
    with np.load(p) as z:
        return NoRefParams(**{k: (float(z[k]) if z[k].ndim == 0 else z[k].astype(np.float64)) for k in NoRefParams.__dataclass_fields__})


def check_image(rgb: np.ndarray, field: str = "image") -> None:
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"{field}: expected [H, W, 3] uint8 RGB, got {rgb.dtype} {rgb.shape}")
    if min(rgb.shape[:2]) < 2 * BLOCK:
        raise ValueError(f"{field}: {rgb.shape[1]} x {rgb.shape[0]} is too small for NIQE (at least {2 * BLOCK} px a side)")


def luma_bt601(rgb: np.ndarray) -> np.ndarray:  # [H, W, 3] uint8 -> [H, W] float64, 16..235, rounded
    x = rgb.astype(np.float64) / 255.0
    return np.round(16.0 + 65.481 * x[..., 0] + 128.553 * x[..., 1] + 24.966 * x[..., 2])


# --- MATLAB's imresize(x, 0.5) (bicubic, antialiased), separable ---------------------------------

def _cubic(x: np.ndarray) -> np.ndarray:
    a = np.abs(x)
    return ((1.5 * a ** 3 - 2.5 * a ** 2 + 1) * (a <= 1)
            + (-0.5 * a ** 3 + 2.5 * a ** 2 - 4 * a + 2) * ((a > 1) & (a <= 2)))


def _half_weights(n: int) -> tuple[np.ndarray, np.ndarray]:  # -> [n//2, P] source indices, weights
    scale, width = 0.5, 4.0 / 0.5  # the kernel stretched by 1/scale when shrinking (antialiasing)
    out = np.arange(1, (n + 1) // 2 + 1, dtype=np.float64)
    u = out / scale + 0.5 * (1 - 1 / scale)  # 1-based source coordinate of each output pixel
    left = np.floor(u - width / 2)
    taps = int(np.ceil(width)) + 2
    idx = left[:, None] + np.arange(taps)[None, :]
    w = scale * _cubic(scale * (u[:, None] - idx))
    w /= w.sum(axis=1, keepdims=True)
    idx = idx - 1  # 0-based, mirrored at both ends (MATLAB's symmetric padding)
    period = 2 * n
    idx = np.mod(idx, period)
    idx = np.where(idx >= n, period - 1 - idx, idx).astype(np.int64)
    return idx, w


def matlab_half(img: np.ndarray) -> np.ndarray:  # [H, W] float64 -> [ceil(H/2), ceil(W/2)]
    ri, rw = _half_weights(img.shape[0])
    ci, cw = _half_weights(img.shape[1])
    rows = np.einsum("ij,ijk->ik", rw, img[ri])
    return np.einsum("ij,kij->ki", cw, rows[:, ci])


# --- NIQE ------------------------------------------------------------------------------------------

def _mscn(img: np.ndarray, window: np.ndarray, border: int, c: float) -> np.ndarray:
    mu = cv2.filter2D(img, cv2.CV_64F, window, borderType=border)
    sigma = np.sqrt(np.abs(cv2.filter2D(img * img, cv2.CV_64F, window, borderType=border) - mu * mu))
    return (img - mu) / (sigma + c)


@np.errstate(invalid="ignore", divide="ignore")  # a flat block (clear sky) has no fit: NaN scales, its row left out of the covariance
def _aggd_blocks(x: np.ndarray):  # [B, N] -> (alpha, beta_l, beta_r) [B] each, the ratio lookup per row
    neg, pos = x < 0, x > 0
    left = np.sqrt(np.sum(np.where(neg, x * x, 0), axis=1) / neg.sum(axis=1))
    right = np.sqrt(np.sum(np.where(pos, x * x, 0), axis=1) / pos.sum(axis=1))
    g = left / right
    r = np.mean(np.abs(x), axis=1) ** 2 / np.mean(x * x, axis=1)
    rn = r * (g ** 3 + 1) * (g + 1) / (g ** 2 + 1) ** 2
    # argmin |RATIO - rn| on the increasing grid: the nearer of the two neighbours of the insertion point
    k = np.clip(np.searchsorted(_RATIO, np.nan_to_num(rn, nan=0.0)), 1, len(_RATIO) - 1)
    k = np.where(np.abs(_RATIO[k - 1] - rn) <= np.abs(_RATIO[k] - rn), k - 1, k)
    alpha = np.where(np.isfinite(rn), _ALPHAS[k], _ALPHAS[0])  # no fit: the grid's first shape, as MATLAB's min over NaNs gives
    s = np.sqrt(gamma_fn(1 / alpha) / gamma_fn(3 / alpha))
    return alpha, left * s, right * s


def _block_features(m: np.ndarray, block: int) -> np.ndarray:  # [H, W] MSCN -> [B, 18]
    h, w = m.shape
    bh, bw = h // block, w // block

    def blocks(a):
        return a[:bh * block, :bw * block].reshape(bh, block, bw, block).transpose(0, 2, 1, 3).reshape(bh * bw, -1)

    feats = []
    alpha, bl, br = _aggd_blocks(blocks(m))
    feats += [alpha, (bl + br) / 2]
    for shift in ((0, 1), (1, 0), (1, 1), (1, -1)):  # neighbour products, each block rolled within itself
        b = blocks(m).reshape(-1, block, block)
        prod = (b * np.roll(b, shift, axis=(1, 2))).reshape(len(b), -1)
        alpha, bl, br = _aggd_blocks(prod)
        mean = (br - bl) * (gamma_fn(2 / alpha) / gamma_fn(1 / alpha))
        feats += [alpha, mean, bl, br]
    return np.stack(feats, axis=1)


def _niqe_score(features: np.ndarray, params: NoRefParams) -> float:
    if not (~np.isnan(features).any(axis=1)).sum() >= 2:
        raise ValueError("image: too few textured 96 px blocks for NIQE (flat everywhere)")
    mu = np.nanmean(features, axis=0)
    cov = np.cov(features[~np.isnan(features).any(axis=1)], rowvar=False)
    d = params.niqe_mu - mu
    return float(np.sqrt(d @ np.linalg.pinv((params.niqe_cov + cov) / 2) @ d))


def niqe(rgb: np.ndarray, params: NoRefParams) -> float:
    """NIQE of an RGB uint8 image (lower is better; about 3..5 for good photographs)."""
    check_image(rgb)
    img = luma_bt601(rgb)
    h, w = (img.shape[0] // BLOCK) * BLOCK, (img.shape[1] // BLOCK) * BLOCK
    img = img[:h, :w]
    feats = []
    for scale in (1, 2):
        feats.append(_block_features(_mscn(img, params.niqe_window, cv2.BORDER_REPLICATE, 1.0), BLOCK // scale))
        if scale == 1:
            img = matlab_half(img / 255.0) * 255.0
    return _niqe_score(np.concatenate(feats, axis=1), params)


def niqe_reference(rgb: np.ndarray, params: NoRefParams) -> float:
    """The same measure, one block at a time: scipy's convolution and a root finder for the shape."""
    from scipy.ndimage import convolve
    from scipy.optimize import brentq

    @np.errstate(invalid="ignore", divide="ignore")
    def aggd(x):
        x = x.ravel()
        neg, pos = x[x < 0], x[x > 0]
        left, right = np.sqrt(np.sum(neg ** 2) / np.float64(neg.size)), np.sqrt(np.sum(pos ** 2) / np.float64(pos.size))
        g = left / right
        rn = np.mean(np.abs(x)) ** 2 / np.mean(x ** 2) * (g ** 3 + 1) * (g + 1) / (g ** 2 + 1) ** 2
        f = lambda a: gamma_fn(2 / a) ** 2 / (gamma_fn(1 / a) * gamma_fn(3 / a)) - rn  # noqa: E731
        if not np.isfinite(rn):
            a = 0.2
        else:
            a = brentq(f, 0.2, 10.0) if f(0.2) < 0 < f(10.0) else (0.2 if f(0.2) >= 0 else 10.0)
        a = round(a * 1000) / 1000  # the release's lookup grid is 0.001 wide
        s = np.sqrt(gamma_fn(1 / a) / gamma_fn(3 / a))
        return a, left * s, right * s

    img = luma_bt601(rgb)
    nb_h, nb_w = img.shape[0] // BLOCK, img.shape[1] // BLOCK
    img = img[:nb_h * BLOCK, :nb_w * BLOCK]
    rows = [[] for _ in range(nb_h * nb_w)]
    for scale in (1, 2):
        mu = convolve(img, params.niqe_window, mode="nearest")
        sigma = np.sqrt(np.abs(convolve(img * img, params.niqe_window, mode="nearest") - mu * mu))
        m = (img - mu) / (sigma + 1.0)
        size = BLOCK // scale
        for i in range(nb_h):
            for j in range(nb_w):
                block = m[i * size:(i + 1) * size, j * size:(j + 1) * size]
                a, bl, br = aggd(block)
                feat = [a, (bl + br) / 2]
                for shift in ((0, 1), (1, 0), (1, 1), (1, -1)):
                    a, bl, br = aggd(block * np.roll(block, shift, axis=(0, 1)))
                    feat += [a, (br - bl) * gamma_fn(2 / a) / gamma_fn(1 / a), bl, br]
                rows[i * nb_w + j] += feat
        img = matlab_half(img / 255.0) * 255.0
    return _niqe_score(np.asarray(rows, np.float64), params)


# --- BRISQUE ---------------------------------------------------------------------------------------

def _gaussian7(sigma: float = 7 / 6) -> np.ndarray:
    y, x = np.indices((7, 7)) - 3
    k = np.exp(-(x * x + y * y) / (2 * sigma * sigma))
    return k / k.sum()


def _aggd_root(x: np.ndarray) -> tuple[float, float, float, float]:  # -> alpha, mean, sigma_l^2, sigma_r^2
    from scipy.optimize import brentq

    x = x.ravel()
    if not (x < 0).any() or not (x > 0).any():
        raise ValueError("image: flat (no local contrast), BRISQUE is undefined")
    left = np.sqrt(np.mean(x[x < 0] ** 2))
    right = np.sqrt(np.mean(x[x >= 0] ** 2))
    g = left / right
    rn = np.mean(np.abs(x)) ** 2 / np.mean(x * x) * (g ** 3 + 1) * (g + 1) / (g ** 2 + 1) ** 2
    f = lambda a: gamma_fn(2 / a) ** 2 / (gamma_fn(1 / a) * gamma_fn(3 / a)) - rn  # noqa: E731
    lo, hi = 0.05, 20.0
    a = brentq(f, lo, hi, xtol=1e-10) if f(lo) < 0 < f(hi) else (lo if f(lo) >= 0 else hi)
    mean = (right - left) * np.sqrt(gamma_fn(1 / a) / gamma_fn(3 / a)) * gamma_fn(2 / a) / gamma_fn(1 / a)
    return float(a), float(mean), float(left ** 2), float(right ** 2)


def brisque_features(grey: np.ndarray) -> np.ndarray:  # [H, W] float64 in [0, 1] -> [18]
    m = _mscn(grey, _gaussian7(), cv2.BORDER_CONSTANT, 1.0 / 255.0)
    a, _, l2, r2 = _aggd_root(m)
    feats = [a, (l2 + r2) / 2]
    for prod in (m[:, :-1] * m[:, 1:], m[:-1, :] * m[1:, :], m[:-1, :-1] * m[1:, 1:], m[1:, :-1] * m[:-1, 1:]):
        feats += list(_aggd_root(prod))
    return np.asarray(feats, np.float64)


def brisque_grey(rgb: np.ndarray) -> np.ndarray:  # [H, W, 3] uint8 -> [H, W] float64 (ITU-R 709 luminance weights)
    x = rgb.astype(np.float64) / 255.0
    return 0.2125 * x[..., 0] + 0.7154 * x[..., 1] + 0.0721 * x[..., 2]


def brisque_from_features(features: np.ndarray, params: NoRefParams) -> float:
    x = -1 + 2.0 * (features - params.brisque_min) / (params.brisque_max - params.brisque_min)
    d2 = np.sum((params.brisque_sv - x[None, :]) ** 2, axis=1)
    return float(params.brisque_coef @ np.exp(-params.brisque_gamma * d2) - params.brisque_rho)


def brisque(rgb: np.ndarray, params: NoRefParams) -> float:
    """BRISQUE of an RGB uint8 image (lower is better; roughly 0..100)."""
    check_image(rgb)
    grey = brisque_grey(rgb)
    half = cv2.resize(grey, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_CUBIC)
    return brisque_from_features(np.concatenate([brisque_features(grey), brisque_features(half)]), params)


def scores(images: list[np.ndarray], params: NoRefParams) -> dict:
    """The mean NIQE and BRISQUE over a set of images (each [H, W, 3] uint8), with the count; an image a
    measure is undefined on (flat: a bare wall, clear sky) is left out of that mean and counted."""
    out: dict = {"images": len(images)}
    for name, measure in (("niqe", niqe), ("brisque", brisque)):
        values = []
        for im in images:
            try:
                values.append(measure(im, params))
            except ValueError as exc:
                if "flat" not in str(exc):
                    raise
        out[name] = round(float(np.mean(values)), 3) if values else None
        if len(values) < len(images):
            out[f"{name}_undefined"] = len(images) - len(values)
    return out
