"""A rate-distortion budget for the lift: the cheapest single-pixel Gaussians merged into pairs and quads.

On a photo textured everywhere the quadtree (``strata.ops.lift.quadtree_gaussians``) keeps one Gaussian a
pixel nearly everywhere: colour is nowhere flat enough for a block, and one Gaussian per equal-area pixel
is already 2 / pi = 0.64 per ERP pixel. Texture is not uniform, though: along some directions neighbours
agree (a ridge line, grass blades, a roof's edge) and a pair of them is one Gaussian long along that
direction at little cost. Here the single pixels the quadtree left are tiled into 2 x 2 quads, and each
quad picks one of eight ways to stand (``OPTIONS``): four singles, one pair (top, bottom, left or right)
and two singles, two pairs (the rows, or the columns: the pair oriented along the quad's colour
structure), or one Gaussian for all four. An option's distortion D is the squared colour error of its
groups' mean colours against their pixels (0..255 units, summed over pixels and channels); its rate n is
its Gaussian count. With one multiplier lambda for every quad of every layer, each quad takes the option
minimising D + lambda n (the Lagrangian solution of "least distortion for the count"), and lambda is the
smallest (bisection) that brings the lift's count within its budget: inputs already within it are left
exactly as they were, and where merging must happen it happens where it costs least first.

lambda is bounded by the image's own noise (``noise_sigma``, Immerkaer's estimator): no pair merges whose
pixels differ by more than ``MAX_NOISE`` noise standard deviations (D per saved Gaussian 1.5 delta^2 for a
pair differing by delta in every channel), so a budget the texture cannot meet is missed rather than
bought with smeared detail (1024 px, the whole build, against no budget: MAX_NOISE 3 -> sunset photo
-0.13 dB at 0.589 Gaussians per pixel, alpine -0.11 at 0.521; 3.5 -> alpine -0.16 at 0.507, granite lake
-0.32 at 0.545; 4 -> alpine -0.21 at 0.493, granite -0.38 at 0.537; 6 -> granite -0.66 at 0.511). A group must also lie on one surface: its depths spread by at most
``DEPTH_TOL`` of their mean. Rows the polar runs own (``polar_run_length`` > 1) are left to them.

The merged Gaussians are ``pixel_gaussians`` spanning their group (``across`` / ``tall``): on the surface,
projecting from the capture point to the group's footprint, with the group's mean point and colour; the
colour solve and the refinement that follow correct what one colour per group cannot hold.
"""

from __future__ import annotations

import numpy as np

from .lift import InitGaussians, erp_points, pixel_gaussians, polar_run_length

# the groups of a quad [[a, b], [c, d]] (flat indices 0..3) and the eight options: groups taken, Gaussians
GROUPS = ((0, 1), (2, 3), (0, 2), (1, 3), (0, 1, 2, 3))  # top, bottom, left, right, all
OPTIONS = ((), (0,), (1,), (2,), (3,), (0, 1), (2, 3), (4,))
RATE = np.array([4, 3, 3, 3, 3, 2, 2, 1], np.int64)
DEPTH_TOL = 0.016  # a group's depths may spread by this share of their mean (the polar runs' test)
BISECTION_STEPS = 64  # budget_lambda's halvings at most: 64 take the cap down to 5e-20 of itself
MAX_NOISE = 4.0  # lambda at most: a pair differing by this many noise sigmas in every channel (measured: module docstring)


def noise_sigma(rgb: np.ndarray) -> float:  # [H, W, 3] uint8 -> the noise standard deviation, 0..255
    """Immerkaer (1996): the mean absolute response to the Laplacian-difference mask, which cancels
    locally planar intensity, scaled to the std of white noise (sqrt(pi / 2) / 6)."""
    g = rgb.astype(np.float64).mean(axis=2)
    if min(g.shape) < 3:
        return 0.0
    r = (g[:-2, :-2] - 2 * g[:-2, 1:-1] + g[:-2, 2:] - 2 * g[1:-1, :-2] + 4 * g[1:-1, 1:-1] - 2 * g[1:-1, 2:]
         + g[2:, :-2] - 2 * g[2:, 1:-1] + g[2:, 2:])
    return float(np.sqrt(np.pi / 2.0) / 6.0 * np.abs(r).mean())


def max_lambda(sigma: float) -> float:
    return 1.5 * (MAX_NOISE * sigma) ** 2


def mergeable_singles(g: InitGaussians, h: int) -> np.ndarray:  # [H, W] bool
    """The pixels standing alone (their own Gaussian of one pixel) on rows the polar runs do not own."""
    if len(g.pixels) == 0:
        return np.zeros(g.owner.shape, bool)
    single = (g.owner >= 0) & (g.pixels[np.maximum(g.owner, 0)] == 1)
    return single & (polar_run_length(h, g.owner.shape[1]) == 1)[:, None]


class QuadOptions:
    """Every 2 x 2 quad (top-left pixel at even row and column) with at least one mergeable group:
    ``rows``, ``cols`` [Q] its top-left pixel; ``cost`` [Q, 8] each option's distortion (inf: not allowed)."""

    def __init__(self, rgb: np.ndarray, depth: np.ndarray, candidate: np.ndarray):
        h, w = depth.shape
        hq, wq = h // 2, w // 2

        def quads(a: np.ndarray) -> np.ndarray:  # [H, W, ...] -> [hq, wq, 4, ...]
            a = a[: 2 * hq, : 2 * wq]
            return a.reshape(hq, 2, wq, 2, *a.shape[2:]).swapaxes(1, 2).reshape(hq, wq, 4, *a.shape[2:])
        ok, col, dep = quads(candidate), quads(rgb.astype(np.float64)), quads(depth.astype(np.float64))
        group_cost = []
        for members in GROUPS:
            m = list(members)
            c, d = col[:, :, m], dep[:, :, m]
            with np.errstate(invalid="ignore"):
                valid = ok[:, :, m].all(axis=2) & (d.max(axis=2) - d.min(axis=2) <= DEPTH_TOL * d.mean(axis=2))
            cost = ((c - c.mean(axis=2, keepdims=True)) ** 2).sum(axis=(2, 3))
            group_cost.append(np.where(valid, cost, np.inf))
        gc = np.stack(group_cost, -1)  # [hq, wq, 5]
        keep = np.isfinite(gc).any(axis=-1)
        self.rows, self.cols = (2 * x for x in np.nonzero(keep))
        gc = gc[keep]
        self.cost = np.stack([gc[:, list(o)].sum(axis=1) if o else np.zeros(len(gc)) for o in OPTIONS], 1)

    def choose(self, lam: float) -> np.ndarray:  # [Q] int: the option minimising D + lambda n (the first of ties)
        return np.argmin(self.cost + lam * RATE[None, :], axis=1) if len(self.cost) else np.zeros(0, np.int64)

    def saved(self, lam: float) -> int:  # Gaussians fewer than four singles a quad
        return int((4 - RATE[self.choose(lam)]).sum())


def quad_choice_reference(rgb: np.ndarray, depth: np.ndarray, candidate: np.ndarray, lam: float) -> dict[tuple[int, int], int]:
    """``QuadOptions(...).choose(lam)`` one quad at a time, for the test: {(row, col): option} for the quads
    where some group may merge."""
    h, w = depth.shape
    out = {}
    for r in range(0, h - 1, 2):
        for c in range(0, w - 1, 2):
            px = [(r, c), (r, c + 1), (r + 1, c), (r + 1, c + 1)]
            costs = []
            for members in GROUPS:
                sel = [px[k] for k in members]
                d = np.array([float(depth[p]) for p in sel])
                if not all(candidate[p] for p in sel) or not d.max() - d.min() <= DEPTH_TOL * d.mean():
                    costs.append(np.inf)
                    continue
                cols = np.array([rgb[p].astype(np.float64) for p in sel])
                costs.append(float(((cols - cols.mean(axis=0)) ** 2).sum()))
            if all(np.isinf(costs)):
                continue
            best, best_value = 0, np.inf
            for k, option in enumerate(OPTIONS):
                value = sum(costs[i] for i in option) + lam * RATE[k]
                if value < best_value:
                    best, best_value = k, value
            out[(r, c)] = best
    return out


def budget_lambda(options: list[QuadOptions], excess: int, cap: float) -> float:
    """The smallest lambda (within 1e-3 relative, at most ``cap``) at which the quads of all ``options``
    together save ``excess`` Gaussians; ``cap`` where even it does not."""
    if excess <= 0:
        return 0.0

    def saved(lam: float) -> int:
        return sum(o.saved(lam) for o in options)
    if saved(cap) <= excess:
        return cap
    lo, hi = 0.0, cap
    # at most BISECTION_STEPS halvings: where merges that cost nothing meet the excess (flat colours: a procedural
    # street at 512 px) the answer is lambda -> 0+, hi halves towards 0 and 1e-3 hi underflows with it, so the
    # relative test alone never ended (the build hung there)
    for _ in range(BISECTION_STEPS):
        if hi - lo <= 1e-3 * hi:
            break
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if saved(mid) >= excess else (mid, hi)
    return hi


def apply_merges(g: InitGaussians, rgb: np.ndarray, depth: np.ndarray, quads: QuadOptions, choice: np.ndarray) -> tuple[InitGaussians, int]:
    """-> (``g`` with the chosen groups' single-pixel Gaussians replaced by one Gaussian per group, the
    Gaussians saved). The new Gaussians come last; ``owner`` follows."""
    h, w = depth.shape
    dr = np.array([0, 0, 1, 1])
    dc = np.array([0, 1, 0, 1])
    grows, gcols, gtall, gacross, members = [], [], [], [], []
    for k, option in enumerate(OPTIONS):
        sel = choice == k
        for gi in option:
            m = np.array(GROUPS[gi])
            r0, c0 = quads.rows[sel] + dr[m].min(), quads.cols[sel] + dc[m].min()
            grows.append(r0)
            gcols.append(c0)
            gtall.append(np.full(len(r0), dr[m].max() - dr[m].min() + 1))
            gacross.append(np.full(len(r0), dc[m].max() - dc[m].min() + 1))
            members.append(np.stack([quads.rows[sel][:, None] + dr[m], quads.cols[sel][:, None] + dc[m]], -1))  # [n, k, 2]
    if not grows or sum(len(x) for x in grows) == 0:
        return g, 0
    rows, cols, tall, across = (np.concatenate(x) for x in (grows, gcols, gtall, gacross))
    pts = erp_points(depth)
    col = rgb.astype(np.float64)
    positions, colours, pix_r, pix_c, group_of = [], [], [], [], []
    start = 0
    for mem in members:
        n, k = mem.shape[:2]
        pr, pc = mem[..., 0], mem[..., 1]
        positions.append(pts[pr, pc].mean(axis=1))
        colours.append(col[pr, pc].mean(axis=1) / 255.0)
        pix_r.append(pr.ravel())
        pix_c.append(pc.ravel())
        group_of.append(np.repeat(np.arange(start, start + n), k))
        start += n
    pix_r, pix_c, group_of = np.concatenate(pix_r), np.concatenate(pix_c), np.concatenate(group_of)
    scales, quats = pixel_gaussians(pts, rows, cols, h, w, across=across, tall=tall)
    gone = np.zeros(len(g.positions), bool)
    gone[g.owner[pix_r, pix_c]] = True
    remap = np.cumsum(~gone) - 1
    kept = np.flatnonzero(~gone)
    owner = np.where(g.owner >= 0, remap[np.maximum(g.owner, 0)], -1).astype(np.int32)
    owner[pix_r, pix_c] = len(kept) + group_of
    anchors = np.stack([rows + tall // 2, cols + across // 2], 1)
    out = InitGaussians(np.concatenate([g.positions[kept], np.concatenate(positions)]),
                        np.concatenate([g.scales[kept], scales]), np.concatenate([g.rotations[kept], quats]),
                        np.concatenate([g.colors[kept], np.concatenate(colours)]),
                        np.concatenate([g.pixels[kept], (tall * across).astype(np.float64)]),
                        None if g.anchors is None else np.concatenate([g.anchors[kept], anchors]), owner)
    return out, int(gone.sum() - len(rows))
