"""Superpixels on an equirectangular image and the region graph over them.

SLIC (OpenCV ximgproc) runs on a horizontally wrap-padded copy so regions at the seam keep their
shape; the graph then joins regions across the seam (column W-1 touches column 0) and across each
pole (row 0 touches the pixel half a turn away), so merging treats the panorama as the sphere it is.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .erp import erp_latitudes


def slic_labels(rgb: np.ndarray,  # [H, W, 3] uint8
                region_size: int, ruler: float = 10.0, iterations: int = 10) -> np.ndarray:  # [H, W] int32, 0..n-1
    h, w = rgb.shape[:2]
    region_size = int(max(4, region_size))
    pad = min(w, 2 * region_size)
    lab = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2LAB)
    padded = np.concatenate([lab[:, w - pad:], lab, lab[:, :pad]], axis=1)
    slic = cv2.ximgproc.createSuperpixelSLIC(padded, cv2.ximgproc.SLIC, region_size, float(ruler))
    slic.iterate(iterations)
    slic.enforceLabelConnectivity(25)
    labels = slic.getLabels()[:, pad:pad + w]
    _, relabelled = np.unique(labels, return_inverse=True)
    return relabelled.reshape(h, w).astype(np.int32)


def relabel(labels: np.ndarray) -> tuple[np.ndarray, int]:
    _, inverse = np.unique(labels, return_inverse=True)
    out = inverse.reshape(labels.shape).astype(np.int32)
    return out, int(out.max()) + 1 if out.size else 0


def adjacency(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Region pairs that touch (4-neighbourhood on the sphere), and how many pixel edges they share.
    -> pairs [E, 2] (a < b), counts [E]."""
    h, w = labels.shape
    a = [labels[:, :-1].ravel(), labels[:-1, :].ravel(), labels[:, -1], labels[0, :w // 2], labels[-1, :w // 2]]
    b = [labels[:, 1:].ravel(), labels[1:, :].ravel(), labels[:, 0], labels[0, w // 2:w // 2 * 2], labels[-1, w // 2:w // 2 * 2]]
    a, b = np.concatenate(a), np.concatenate(b)
    keep = a != b
    lo, hi = np.minimum(a[keep], b[keep]), np.maximum(a[keep], b[keep])
    n = int(labels.max()) + 1
    keys = lo.astype(np.int64) * n + hi
    uniq, counts = np.unique(keys, return_counts=True)
    return np.stack([uniq // n, uniq % n], axis=1).astype(np.int32), counts


@dataclass
class RegionStats:
    count: np.ndarray  # [n] pixels
    weight: np.ndarray  # [n] solid angle (sum of cos(latitude))
    lab: np.ndarray  # [n, 3] mean CIELAB (L 0..100)
    lab_std: np.ndarray  # [n] RMS deviation from the mean colour
    row_min: np.ndarray  # [n]
    row_max: np.ndarray  # [n]


def lab_pixels(rgb: np.ndarray) -> np.ndarray:
    """[H, W, 3] float64 CIELAB (L 0..100) of a uint8 RGB image: the colour space the regions are compared in."""
    return cv2.cvtColor(np.ascontiguousarray(rgb).astype(np.float32) / 255.0, cv2.COLOR_RGB2LAB).astype(np.float64)


def region_stats(labels: np.ndarray, rgb: np.ndarray) -> RegionStats:
    h, w = labels.shape
    n = int(labels.max()) + 1
    flat = labels.ravel()
    lab = lab_pixels(rgb).reshape(-1, 3)
    count = np.bincount(flat, minlength=n).astype(np.float64)
    lat = erp_latitudes(h)
    weight = np.bincount(flat, weights=np.repeat(np.cos(lat), w), minlength=n)
    safe = np.maximum(count, 1)
    mean = np.stack([np.bincount(flat, weights=lab[:, c], minlength=n) / safe for c in range(3)], axis=1)
    sq = np.bincount(flat, weights=((lab - mean[flat]) ** 2).sum(axis=1), minlength=n) / safe
    rows = np.repeat(np.arange(h), w)
    row_min = np.full(n, h, np.int64)
    row_max = np.full(n, -1, np.int64)
    np.minimum.at(row_min, flat, rows)
    np.maximum.at(row_max, flat, rows)
    return RegionStats(count, weight, mean, np.sqrt(sq), row_min, row_max)


class UnionFind:
    def __init__(self, n: int):
        self.parent = np.arange(n)

    def find(self, i: int) -> int:
        root = i
        while self.parent[root] != root:
            root = self.parent[root]
        while self.parent[i] != root:
            self.parent[i], i = root, self.parent[i]
        return int(root)

    def union(self, a: int, b: int) -> int:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)
        return min(ra, rb)

    def labels(self) -> np.ndarray:
        return np.array([self.find(i) for i in range(len(self.parent))])


def grow_regions(seeds: np.ndarray, pairs: np.ndarray, stats: RegionStats, allowed: np.ndarray, delta_e: float,
          texture: float | None) -> np.ndarray:
    """Regions reachable from the seeds through neighbours of similar colour (and low texture)."""
    n = len(stats.count)
    neighbours: list[list[int]] = [[] for _ in range(n)]
    for a, b in pairs:
        neighbours[a].append(b)
        neighbours[b].append(a)
    member = np.zeros(n, bool)
    queue = deque(int(i) for i in np.flatnonzero(seeds & allowed))
    member[list(queue)] = True
    while queue:
        i = queue.popleft()
        for j in neighbours[i]:
            if member[j] or not allowed[j]:
                continue
            if texture is not None and stats.lab_std[j] > texture:
                continue
            if np.linalg.norm(stats.lab[i] - stats.lab[j]) < delta_e:
                member[j] = True
                queue.append(j)
    return member


def region_components(pairs: np.ndarray, keep: np.ndarray, n: int) -> np.ndarray:
    """[n] component label of each region over the neighbour ``pairs`` where ``keep`` [len(pairs)] holds."""
    a, b = pairs[keep, 0], pairs[keep, 1]
    graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n, n))
    return connected_components(graph, directed=False)[1]
