"""Level of detail: coarse-to-fine levels of a file's Gaussians (SPEC.md section 6.2).

A level is made from the next finer one by grouping nearby Gaussians (the leaves
of an adaptive octree: a cell holding at most ``max_children`` Gaussians is one
group) and replacing each group by one Gaussian whose moments match the group's:
with weights w = opacity x cross-section (the product of the two largest standard
deviations, so a flat surfel counts by its area),

    mean        mu  = sum w mu_i / W
    covariance  S   = sum w (S_i + k (mu_i - mu)(mu_i - mu)^T) / W
    colour, SH  c   = sum w c_i / W
    opacity     a   = min(1, sum w / cross-section(S))   (the group's covered area is kept)

so a parent covers its children's extent, colour and opacity. k = 1 is plain moment matching; its
parents are too narrow to tile (children spread evenly over a cell of side L give a standard deviation
of L / sqrt(12), and neighbouring parents leave dark seams between them), so the default k = 3 puts a
uniform cell's edges at one standard deviation, as the children's own footprints overlap. ``merge_groups`` is
the vectorised path; ``merge_groups_reference`` states the same sums one group at
a time, and tests compare them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..ops.rasterize_reference import quaternion_to_matrix
from .splats import Splats

MORTON_BITS = 21  # per axis: 63 bits in a uint64
MIN_STD = 1e-6  # metres: the smallest standard deviation a merged Gaussian gets
_TINY = 1e-20


@dataclass(frozen=True)
class LodConfig:
    """How coarse levels are made (defaults: about 7 Gaussians per parent, so the levels add ~15 % Gaussians)."""

    max_children: int = 32  # an octree cell with at most this many Gaussians becomes one parent
    min_splats: int = 4096  # a file (or level) with fewer Gaussians gets no coarser level
    max_levels: int = 6  # coarser levels at most
    min_reduction: float = 2.0  # a level must have at most 1 / min_reduction of the finer level's Gaussians
    spread: float = 3.0  # k: the weight of the children's spread in the parent's covariance (1: moment matching)

    def __post_init__(self) -> None:
        if self.max_children < 2:
            raise ValueError(f"LodConfig.max_children={self.max_children}: at least 2 Gaussians merge into one")
        if self.min_splats < 1:
            raise ValueError(f"LodConfig.min_splats={self.min_splats}: must be at least 1")
        if not 0 <= self.max_levels <= 16:
            raise ValueError(f"LodConfig.max_levels={self.max_levels}: use 0 to 16")
        if not self.min_reduction > 1:
            raise ValueError(f"LodConfig.min_reduction={self.min_reduction}: must be above 1")
        if not 1 <= self.spread <= 10:
            raise ValueError(f"LodConfig.spread={self.spread}: use 1 (moment matching) to 10")


def _spread_bits(v: np.ndarray) -> np.ndarray:  # [N] uint64 < 2^21 -> every third bit
    v = v & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


def morton_codes(positions: np.ndarray) -> np.ndarray:  # [N, 3] metres -> [N] uint64
    """Z-order keys of the positions quantised to 21 bits per axis inside their bounding cube."""
    lo = positions.min(0)
    extent = float((positions.max(0) - lo).max()) or 1.0
    q = np.clip((positions - lo) / extent * (2**MORTON_BITS - 1), 0, 2**MORTON_BITS - 1).astype(np.uint64)
    return _spread_bits(q[:, 0]) | (_spread_bits(q[:, 1]) << np.uint64(1)) | (_spread_bits(q[:, 2]) << np.uint64(2))


def octree_groups(positions: np.ndarray,  # [N, 3] metres
                  max_children: int) -> np.ndarray:  # [N] int64 group ids 0..G-1
    """Each Gaussian's group: the largest octree cell around it that holds at most ``max_children``."""
    n = len(positions)
    if n == 0:
        return np.zeros(0, np.int64)
    keys = morton_codes(positions.astype(np.float64))
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    group_sorted = np.full(n, -1, np.int64)
    next_id = 0
    for depth in range(MORTON_BITS + 1):
        prefix = sorted_keys >> np.uint64(3 * (MORTON_BITS - depth))
        starts = np.flatnonzero(np.concatenate([[True], prefix[1:] != prefix[:-1]]))
        lengths = np.diff(np.append(starts, n))
        # a cell is taken whole when small enough (or at the last depth: identical keys) and not yet inside a taken cell
        take = ((lengths <= max_children) | (depth == MORTON_BITS)) & (group_sorted[starts] < 0)
        if not take.any():
            continue
        ids = np.full(len(starts), -1, np.int64)
        ids[take] = next_id + np.arange(int(take.sum()))
        next_id += int(take.sum())
        per_point = np.repeat(ids, lengths)
        fresh = per_point >= 0
        group_sorted[fresh] = per_point[fresh]
        if (group_sorted >= 0).all():
            break
    groups = np.empty(n, np.int64)
    groups[order] = group_sorted
    return groups


def covariances(s: Splats) -> np.ndarray:  # -> [N, 3, 3] float64, metres^2
    r = quaternion_to_matrix(s.rotations.astype(np.float64))
    return np.einsum("nij,nj,nkj->nik", r, s.scales.astype(np.float64) ** 2, r)


def _cross_section(stds: np.ndarray) -> np.ndarray:  # [N, 3] -> [N]: product of the two largest
    srt = np.sort(stds, axis=1)
    return srt[:, 1] * srt[:, 2]


def _from_moments(mean: np.ndarray, cov: np.ndarray, colors: np.ndarray, sh: np.ndarray, mass: np.ndarray,
                  antialiased: bool) -> Splats:
    """Gaussians from their mean, covariance, colour, SH and covered mass (sum of w)."""
    evals, evecs = np.linalg.eigh(cov)
    evecs[np.linalg.det(evecs) < 0, :, 0] *= -1  # a rotation, not a reflection
    stds = np.sqrt(np.maximum(evals, MIN_STD**2))
    alphas = np.minimum(1.0, mass / np.maximum(_cross_section(stds), _TINY))
    quats = Rotation.from_matrix(evecs).as_quat()  # xyzw
    return Splats(mean.astype(np.float32), stds.astype(np.float32), quats.astype(np.float32), colors.astype(np.float32),
                  alphas.astype(np.float32), sh.astype(np.float32), antialiased)


def _weights(s: Splats) -> np.ndarray:  # [N] float64: opacity x cross-section
    return np.maximum(s.alphas.astype(np.float64), 0) * _cross_section(s.scales.astype(np.float64))


def merge_groups(s: Splats, groups: np.ndarray, spread: float = 1.0) -> Splats:  # groups: [N] ids 0..G-1, every id used
    """One Gaussian per group, by moment matching (the module docstring's sums), vectorised."""
    g = int(groups.max()) + 1 if len(groups) else 0
    w = _weights(s)
    mass = np.bincount(groups, w, g)
    # a group of fully transparent Gaussians is averaged evenly (its opacity stays 0)
    even = mass[groups] <= _TINY
    wn = np.where(even, 1.0, w) / np.where(even, np.bincount(groups, minlength=g)[groups], mass[groups])

    def wsum(values: np.ndarray) -> np.ndarray:  # [N, ...] -> [G, ...]: sum of wn * values per group
        flat = values.reshape(len(values), -1)
        out = np.stack([np.bincount(groups, flat[:, c] * wn, g) for c in range(flat.shape[1])], 1) if flat.shape[1] else np.zeros((g, 0))
        return out.reshape((g,) + values.shape[1:])

    pos = s.positions.astype(np.float64)
    mean = wsum(pos)
    d = pos - mean[groups]
    cov = wsum(covariances(s) + spread * d[:, :, None] * d[:, None, :])
    return _from_moments(mean, cov, wsum(s.colors.astype(np.float64)), wsum(s.sh.astype(np.float64)), mass, s.antialiased)


def merge_groups_reference(s: Splats, groups: np.ndarray, spread: float = 1.0) -> Splats:
    """The slow reference: the same sums, one group and one Gaussian at a time."""
    g = int(groups.max()) + 1 if len(groups) else 0
    k = s.sh.shape[1]
    means, covs, cols, shs, masses = np.zeros((g, 3)), np.zeros((g, 3, 3)), np.zeros((g, 3)), np.zeros((g, k, 3)), np.zeros(g)
    for j in range(g):
        members = np.flatnonzero(groups == j)
        ws = []
        for i in members:
            stds = np.sort(s.scales[i].astype(np.float64))
            ws.append(max(float(s.alphas[i]), 0.0) * stds[1] * stds[2])
        total = sum(ws)
        weights = [x / total for x in ws] if total > _TINY else [1.0 / len(members)] * len(members)
        mu = sum(wi * s.positions[i].astype(np.float64) for wi, i in zip(weights, members))
        sigma = np.zeros((3, 3))
        for wi, i in zip(weights, members):
            r = quaternion_to_matrix(s.rotations[i:i + 1].astype(np.float64))[0]
            dv = s.positions[i].astype(np.float64) - mu
            sigma += wi * (r @ np.diag(s.scales[i].astype(np.float64) ** 2) @ r.T + spread * np.outer(dv, dv))
            cols[j] += wi * s.colors[i]
            shs[j] += wi * s.sh[i]
        means[j], covs[j], masses[j] = mu, sigma, total
    return _from_moments(means, covs, cols, shs, masses, s.antialiased)


def splat_size(s: Splats) -> float:
    """The median largest standard deviation, metres (the viewer's screen-space size of a level)."""
    return float(np.median(s.scales.max(1))) if s.count else 0.0


def build_levels(s: Splats, config: LodConfig = LodConfig()) -> list[Splats]:
    """The coarser levels of ``s``, finest first (empty when ``s`` is too small to need them)."""
    levels: list[Splats] = []
    finer = s
    while len(levels) < config.max_levels and finer.count >= config.min_splats:
        coarser = merge_groups(finer, octree_groups(finer.positions, config.max_children), config.spread)
        if coarser.count * config.min_reduction > finer.count:
            break
        levels.append(coarser)
        finer = coarser
    return levels
