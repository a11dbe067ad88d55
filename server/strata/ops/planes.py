"""Support planes: RANSAC on the background point cloud, and placing an object on them.

- ``fit_planes``: the dominant planes (floor / ground, walls, ceiling, large table tops) found one
  after another with open3d's ``segment_plane`` (RANSAC), each plane's inliers removed before the
  next search, until a plane would hold fewer than ``min_share`` of the points. The normal is turned
  to point into free space (towards the capture point, which is free by construction), so
  ``dot(normal, p) = offset`` with ``offset < 0``; the plane's extent is its inliers' bounding box.
- ``support_under``: the horizontal plane an object at a point rests on (the highest one under it
  whose extent holds the point).
- ``clamp_out_of_walls``: the smallest horizontal push that takes an object's bounding box out of
  every wall it would stand inside.

World frame as in SPEC.md: RUB metres, +Y up, the camera at the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UP = np.array([0.0, 1.0, 0.0])
KINDS = ("floor", "ground", "wall", "ceiling", "table", "other")


@dataclass(frozen=True)
class PlaneFitConfig:
    distance: float = 0.03  # RANSAC inlier distance, metres
    iterations: int = 500  # RANSAC trials per plane
    max_planes: int = 8  # at most this many planes
    min_share: float = 0.03  # a plane must hold at least this share of the (remaining + taken) points
    max_points: int = 60_000  # the cloud is subsampled (evenly) to at most this many points
    horizontal: float = 0.95  # |normal . up| above this: floor / ceiling / table
    vertical: float = 0.2  # |normal . up| below this: a wall
    table_above_floor: float = 0.25  # metres: a horizontal up-facing plane this far above the floor is a table top
    outdoor: bool = False  # the lowest up-facing plane is "ground" instead of "floor"
    seed: int = 0

    def validate(self) -> None:
        if not self.distance > 0:
            raise ValueError(f"planes.distance: {self.distance} must be > 0")
        if not 0 < self.min_share < 1:
            raise ValueError(f"planes.min_share: {self.min_share} must be within (0, 1)")
        if not 1 <= self.max_planes <= 64:
            raise ValueError(f"planes.max_planes: {self.max_planes} must be within 1..64")


@dataclass
class Plane:
    id: str
    kind: str  # one of KINDS
    normal: np.ndarray  # [3] unit, into free space
    offset: float  # dot(normal, p) = offset on the plane, metres
    extent_min: np.ndarray  # [3] inliers' bounding box, metres
    extent_max: np.ndarray  # [3]
    inliers: int

    def to_json(self) -> dict:
        return {"id": self.id, "kind": self.kind, "normal": [float(v) for v in self.normal], "offset": float(self.offset),
                "extent": {"min": [float(v) for v in self.extent_min], "max": [float(v) for v in self.extent_max]},
                "inliers": int(self.inliers)}

    @staticmethod
    def from_json(raw: dict) -> "Plane":
        return Plane(raw["id"], raw["kind"], np.asarray(raw["normal"], np.float64), float(raw["offset"]),
                     np.asarray(raw["extent"]["min"], np.float64), np.asarray(raw["extent"]["max"], np.float64),
                     int(raw.get("inliers", 0)))

    @property
    def up_facing(self) -> bool:
        return float(self.normal[1]) > 0.9

    def height_at(self, x: float, z: float) -> float:
        """y of the plane above / below (x, z) (an up-facing plane only)."""
        return float((self.offset - self.normal[0] * x - self.normal[2] * z) / self.normal[1])

    def support_json(self) -> dict:
        """The object entry's ``support_plane`` (kind, normal, offset)."""
        return {"kind": self.kind, "normal": [float(v) for v in self.normal], "offset": float(self.offset)}


REFINE_STEPS = 10  # least-squares refits of a RANSAC plane at most (they stop once its inliers are stable)


def refine_plane(points: np.ndarray, normal: np.ndarray, offset: float, distance: float,
                 steps: int = REFINE_STEPS) -> tuple[np.ndarray, float, np.ndarray]:
    """A RANSAC plane made exact and reproducible: the points within ``distance`` of it, the least-squares
    plane through them, again until the inliers no longer change. Open3D's RANSAC runs its trials on
    several threads, so the same seed can return a slightly different plane run to run; from any of
    those, the refit settles on the same inliers and so the same plane (and the build's files stay the
    same from run to run). -> unit normal, offset (normal . p = offset on the plane), inlier mask."""
    inlier = np.abs(points @ normal - offset) < distance
    for _ in range(steps):
        if inlier.sum() < 3:
            break
        centre = points[inlier].mean(axis=0)
        _, _, vt = np.linalg.svd(points[inlier] - centre, full_matrices=False)
        fitted = vt[-1] if vt[-1] @ normal >= 0 else -vt[-1]
        normal, offset = fitted, float(fitted @ centre)
        again = np.abs(points @ normal - offset) < distance
        if np.array_equal(again, inlier):
            break
        inlier = again
    return normal, offset, inlier


def fit_planes(points: np.ndarray,  # [N, 3] float, metres, background points
               config: PlaneFitConfig = PlaneFitConfig()) -> list[Plane]:
    """Dominant planes, largest first, then named by orientation and height (see the module docstring)."""
    import open3d as o3d

    config.validate()
    pts = np.asarray(points, np.float64)
    pts = pts[np.isfinite(pts).all(1)]
    if len(pts) > config.max_points:
        pts = pts[np.linspace(0, len(pts) - 1, config.max_points).astype(np.int64)]
    total = len(pts)
    found: list[tuple[np.ndarray, float, np.ndarray]] = []
    o3d.utility.random.seed(config.seed)
    remaining = pts
    while len(found) < config.max_planes and len(remaining) >= max(3, config.min_share * total):
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(remaining))
        model, inliers = cloud.segment_plane(config.distance, 3, config.iterations)
        if len(inliers) < config.min_share * total:
            break
        a, b, c, d = model  # a x + b y + c z + d = 0
        normal = np.array([a, b, c], np.float64)
        length = np.linalg.norm(normal)
        normal, offset, inlier = refine_plane(remaining, normal / length, -d / length, config.distance)
        if inlier.sum() < config.min_share * total:
            break
        if offset > 0:  # the capture point (the origin) is on the free side
            normal, offset = -normal, -offset
        found.append((normal, float(offset), remaining[inlier]))
        remaining = remaining[~inlier]
    return _name_planes(found, config)


def _name_planes(found: list[tuple[np.ndarray, float, np.ndarray]], config: PlaneFitConfig) -> list[Plane]:
    planes = []
    floors = [off / n[1] for n, off, _ in found if n[1] > config.horizontal]  # height y of each up-facing plane
    floor_y = min(floors) if floors else None
    for k, (normal, offset, inl) in enumerate(found):
        ny = float(normal[1])
        if ny > config.horizontal:
            y = offset / ny
            kind = "table" if floor_y is not None and y > floor_y + config.table_above_floor else ("ground" if config.outdoor else "floor")
        elif ny < -config.horizontal:
            kind = "ceiling"
        elif abs(ny) < config.vertical:
            kind = "wall"
        else:
            kind = "other"
        planes.append(Plane(f"plane-{k}", kind, normal, offset, inl.min(0), inl.max(0), len(inl)))
    return planes


def support_under(planes: list[Plane], point: np.ndarray,  # [3] metres, the object's base centre
                  step_up: float = 0.05, margin: float = 0.1, lowest: bool = False) -> Plane | None:
    """The highest up-facing plane whose extent (grown by ``margin``) holds ``point`` in x / z and whose
    height there is at most ``step_up`` above the point (``lowest``: the lowest such plane instead);
    ``None`` when no plane is under it."""
    best, best_y = None, np.inf if lowest else -np.inf
    for plane in planes:
        if not plane.up_facing or plane.kind == "ceiling":
            continue
        inside = all(plane.extent_min[a] - margin <= point[a] <= plane.extent_max[a] + margin for a in (0, 2))
        y = plane.height_at(point[0], point[2])
        if inside and y <= point[1] + step_up and (y < best_y if lowest else y > best_y):
            best, best_y = plane, y
    return best


def nearest_support(planes: list[Plane], point: np.ndarray) -> tuple[Plane | None, np.ndarray]:
    """No plane under ``point``: the up-facing floor / ground / table plane whose extent is nearest in x / z,
    and the point moved onto that extent's edge (x / z only)."""
    best, best_d, best_p = None, np.inf, np.asarray(point, np.float64)
    for plane in planes:
        if not plane.up_facing or plane.kind == "ceiling":
            continue
        p = np.asarray(point, np.float64).copy()
        for a in (0, 2):
            p[a] = np.clip(p[a], plane.extent_min[a], plane.extent_max[a])
        d = float(np.hypot(p[0] - point[0], p[2] - point[2]))
        if d < best_d or (d == best_d and best is not None and plane.height_at(p[0], p[2]) < best.height_at(p[0], p[2])):
            best, best_d, best_p = plane, d, p
    return best, best_p


def clamp_out_of_walls(corners: np.ndarray,  # [8, 3] the object's bounding box corners, world metres
                       planes: list[Plane], clearance: float = 0.01, margin: float = 0.3,
                       ) -> tuple[np.ndarray, list[str]]:  # [3] horizontal push, ids of the walls that pushed
    """Walls are half-spaces: a corner behind a wall (within the wall's extent, grown by ``margin``)
    pushes the whole box back along the wall's normal. Pushes are applied wall after wall (corners
    meeting two walls of a room's corner leave both)."""
    push = np.zeros(3)
    walls = []
    pts = np.asarray(corners, np.float64)
    for plane in planes:
        if plane.kind != "wall":
            continue
        n = plane.normal.copy()
        n[1] = 0.0
        n /= max(np.linalg.norm(n), 1e-12)
        moved = pts + push
        along = [a for a in range(3) if abs(plane.normal[a]) < 0.5]  # the wall's own directions
        near = np.all([(moved[:, a] >= plane.extent_min[a] - margin) & (moved[:, a] <= plane.extent_max[a] + margin)
                       for a in along], axis=0)
        if not near.any():
            continue
        depth = (moved[near] @ plane.normal - plane.offset).min()  # < 0: behind the wall
        if depth < clearance:
            push = push + n * (clearance - depth) / max(float(n @ plane.normal), 1e-6)
            walls.append(plane.id)
    return push, walls


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # unit [3], unit [3] -> [3, 3] the shortest turn of a onto b
    a = np.asarray(a, np.float64) / np.linalg.norm(a)
    b = np.asarray(b, np.float64) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if c < -1 + 1e-9:  # opposite: half a turn about any perpendicular axis
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)
