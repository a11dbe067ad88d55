"""The capture checks' fast paths against their references: SSIM through OpenCV's box filter against skimage."""

from __future__ import annotations

import numpy as np
from skimage.metrics import structural_similarity

from strata.eval.capture import ssim


def test_ssim_equals_skimage() -> None:
    rng = np.random.default_rng(0)
    a = rng.integers(0, 256, (40, 56, 3)).astype(np.uint8)
    smooth = np.clip(np.cumsum(rng.normal(0, 3, (40, 56, 3)), axis=1) + 128, 0, 255).astype(np.uint8)
    seen = []
    for img in (a, smooth):
        for noise in (0.0, 4.0, 30.0):
            b = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
            got, want = ssim(img, b), structural_similarity(img, b, channel_axis=2, data_range=255)
            assert abs(got - want) < 1e-9
            seen.append(got)
    assert seen[0] == seen[3] == 1.0 and seen[2] < seen[1] < 1.0  # identical: 1; falls with the noise
