"""The in-memory Gaussian splat layout every reader produces and every writer takes.

The definitions (units, orders, the colour / opacity meaning) are in
``shared-formats/SPEC.md`` section "Decoded splats"; the TypeScript twin is
``web/src/format/splats.ts``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..ops.sh import C0
from .errors import BundleFormatError

SH_C0 = C0  # Y_0^0 (ops.sh's one definition); colour = 0.5 + SH_C0 * f_dc
MAX_SH_DEGREE = 3


def sh_rest_count(degree: int) -> int:
    """Number of non-DC SH coefficients per colour channel: 0, 3, 8, 15 for degrees 0-3."""
    return (degree + 1) ** 2 - 1


@dataclass
class Splats:
    """N Gaussians in Strata's world frame (RUB, metres)."""

    positions: np.ndarray  # [N, 3] float32, metres, RUB
    scales: np.ndarray  # [N, 3] float32, metres (standard deviations, linear)
    rotations: np.ndarray  # [N, 4] float32, unit quaternion (x, y, z, w)
    colors: np.ndarray  # [N, 3] float32, base colour 0.5 + SH_C0 * f_dc (may leave [0, 1])
    alphas: np.ndarray  # [N] float32, opacity in [0, 1]
    sh: np.ndarray = field(default=None)  # [N, K, 3] float32, K = sh_rest_count(degree)
    antialiased: bool = False  # trained with mip-splatting style antialiasing

    def __post_init__(self) -> None:
        n = len(self.positions)
        if self.sh is None:
            self.sh = np.zeros((n, 0, 3), np.float32)
        self.positions = np.ascontiguousarray(self.positions, np.float32).reshape(n, 3)
        self.scales = np.ascontiguousarray(self.scales, np.float32).reshape(n, 3)
        self.rotations = np.ascontiguousarray(self.rotations, np.float32).reshape(n, 4)
        self.colors = np.ascontiguousarray(self.colors, np.float32).reshape(n, 3)
        self.alphas = np.ascontiguousarray(self.alphas, np.float32).reshape(n)
        self.sh = np.ascontiguousarray(self.sh, np.float32)
        if self.sh.ndim != 3 or self.sh.shape[0] != n or self.sh.shape[2] != 3:
            if n == 0:
                raise BundleFormatError("splats", "sh", "give sh as [0, K, 3] when there are no splats")
            self.sh = self.sh.reshape(n, -1, 3)
        if self.sh.shape[1] not in [sh_rest_count(d) for d in range(MAX_SH_DEGREE + 1)]:
            raise BundleFormatError("splats", "sh", f"{self.sh.shape[1]} coefficients per channel is no SH degree 0-3")

    @property
    def count(self) -> int:
        return len(self.positions)

    @property
    def sh_degree(self) -> int:
        return int(round(np.sqrt(self.sh.shape[1] + 1))) - 1

    def validate_finite(self, fmt: str) -> None:
        """Raise naming the first field holding NaN / Inf, or a bad quaternion."""
        for name in ("positions", "scales", "rotations", "colors", "alphas", "sh"):
            values = getattr(self, name)
            bad = ~np.isfinite(values)
            if bad.any():
                index = int(np.argwhere(bad)[0][0])
                raise BundleFormatError(fmt, f"{name}[{index}]", "value is NaN or infinite")
        if (self.scales <= 0).any():
            index = int(np.argwhere(self.scales <= 0)[0][0])
            raise BundleFormatError(fmt, f"scales[{index}]", "scale must be > 0")
        norms = np.linalg.norm(self.rotations, axis=1)
        if (norms < 1e-8).any():
            index = int(np.argwhere(norms < 1e-8)[0][0])
            raise BundleFormatError(fmt, f"rotations[{index}]", "quaternion has zero length")

    @staticmethod
    def concat(parts: "list[Splats]") -> "Splats":
        """The Gaussians of ``parts`` in order, one set (view-dependent colour left out: degree 0)."""
        if not parts:
            z = np.zeros((0, 3))
            return Splats(z, z, np.zeros((0, 4)), z, np.zeros(0))
        return Splats(*(np.concatenate([getattr(p, k) for p in parts]) for k in ("positions", "scales", "rotations", "colors", "alphas")))

    def subset(self, index: np.ndarray) -> "Splats":
        return Splats(
            self.positions[index], self.scales[index], self.rotations[index], self.colors[index],
            self.alphas[index], self.sh[index], self.antialiased,
        )


def to_u8(x: np.ndarray) -> np.ndarray:
    """round(x) = floor(x + 0.5), clamped to 0..255 (SPEC.md 3.3 "clamp8")."""
    return np.clip(np.floor(x + 0.5), 0, 255).astype(np.uint8)


def normalized_quaternions(q: np.ndarray) -> np.ndarray:  # [N, 4] -> [N, 4] unit, float32
    q = np.asarray(q, np.float64)
    return (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32)


# Real SH basis functions (3DGS order, degrees 1-3) are odd or even in y and z; the
# RDF <-> RUB change (x, y, z) -> (x, -y, -z) is a 180 degree turn about X, so each
# coefficient keeps or flips its sign. Derivation in SPEC.md, "PLY".
_SH_FLIP_YZ = np.array(
    [-1, -1, 1,  # y, z, x
     -1, 1, 1, -1, 1,  # xy, yz, 3z^2-1, xz, x^2-y^2
     -1, 1, -1, -1, 1, -1, 1],  # y(3x^2-y^2), xyz, y(5z^2-1), z(5z^2-3), x(5z^2-1), z(x^2-y^2), x(x^2-3y^2)
    np.float32,
)


def flip_yz(splats: Splats) -> Splats:
    """RUB <-> RDF (its own inverse): negate y and z of positions, quaternion and SH."""
    positions = splats.positions * np.array([1, -1, -1], np.float32)
    rotations = splats.rotations * np.array([1, -1, -1, 1], np.float32)
    k = splats.sh.shape[1]
    sh = splats.sh * _SH_FLIP_YZ[:k, None]
    return Splats(positions, splats.scales.copy(), rotations, splats.colors.copy(), splats.alphas.copy(), sh,
                  splats.antialiased)


def random_splats(n: int, sh_degree: int, seed: int, extent: float = 10.0) -> Splats:
    """Random but representable splats (for round-trip tests and benchmarks)."""
    rng = np.random.default_rng(seed)
    k = sh_rest_count(sh_degree)
    return Splats(
        positions=rng.uniform(-extent, extent, (n, 3)),
        scales=np.exp(rng.uniform(-7.0, 1.0, (n, 3))),
        rotations=normalized_quaternions(rng.normal(size=(n, 4))),
        colors=rng.uniform(0.0, 1.0, (n, 3)),
        alphas=rng.uniform(0.0, 1.0, n),
        sh=rng.uniform(-0.9, 0.85, (n, k, 3)) if k else None,
    )
