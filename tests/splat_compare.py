"""Comparisons of decoded splats within the per-field tolerances of SPEC.md "Tolerances"."""

from __future__ import annotations

import numpy as np

from strata.bundle import Splats


def quat_error(a: np.ndarray, b: np.ndarray) -> float:  # [N, 4] x2 -> max component error, q ~ -q
    if not len(a):
        return 0.0
    a, b = np.asarray(a, np.float64).reshape(-1, 4), np.asarray(b, np.float64).reshape(-1, 4)
    return float(np.minimum(np.abs(a - b).max(1), np.abs(a + b).max(1)).max())


def field_errors(got: Splats, want: dict[str, list[float]] | Splats) -> dict[str, float]:
    """Max |got - want| per tolerance field (scales compared as logs)."""
    w = want if isinstance(want, dict) else {
        "positions": want.positions, "scales": want.scales, "rotations": want.rotations, "colors": want.colors,
        "alphas": want.alphas, "sh": want.sh,
    }
    arr = lambda key: np.asarray(w[key], np.float64)  # noqa: E731
    diff = lambda a, b: float(np.abs(np.asarray(a, np.float64).ravel() - b.ravel()).max()) if b.size else 0.0  # noqa: E731
    errors = {
        "positions": diff(got.positions, arr("positions")),
        "log_scales": diff(np.log(got.scales.astype(np.float64)), np.log(arr("scales"))) if got.count else 0.0,
        "rotations": quat_error(got.rotations, arr("rotations")),
        "colors": diff(got.colors, arr("colors")),
        "alphas": diff(got.alphas, arr("alphas")),
    }
    sh_want = arr("sh").reshape(got.count, -1, 3) if got.count else np.zeros((0, 0, 3))
    if got.sh.shape[1] and got.count:
        errors["sh1"] = diff(got.sh[:, :3], sh_want[:, :3])
        errors["sh_rest"] = diff(got.sh[:, 3:], sh_want[:, 3:]) if got.sh.shape[1] > 3 else 0.0
    return errors


def assert_within(got: Splats, want, tolerance: dict[str, float], what: str) -> None:
    errors = field_errors(got, want)
    over = {k: (v, tolerance[k]) for k, v in errors.items() if v > tolerance[k]}
    assert not over, f"{what}: fields over tolerance (error, tolerance): {over}"
