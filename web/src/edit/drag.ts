/**
 * The maths of dragging an object: a move keeps it on its support plane (SPEC.md: n . p = offset, the
 * normal pointing into free space), a rotation turns it about the plane's normal through its centre.
 * The grabbed point is kept under the cursor: the drag plane is parallel to the support plane through
 * the point where the pick hit, so every step moves the object along the support plane only.
 */
import type { Transform } from '../scene/scene';
import type { Ray } from './picking';
import { add, dot, normalize, quatAxisAngle, quatMul, quatNormalize, quatRotate, scale, sub, type Vec3 } from './vec';

export interface Plane {
  /** unit, into free space */
  normal: Vec3;
  /** n . p = offset */
  offset: number;
}

/** metres: a drag whose ray meets the plane farther than this (near the horizon) is not followed */
export const MAX_DRAG_DISTANCE = 200;
/** rotation per pixel of horizontal mouse motion */
export const ROTATE_RADIANS_PER_PIXEL = Math.PI / 360;

/** The ray parameter where it meets the plane (in front of the origin), or null. */
export function rayPlane(ray: Ray, plane: Plane): number | null {
  const denom = dot(plane.normal, ray.dir);
  if (Math.abs(denom) < 1e-9) return null;
  const t = (plane.offset - dot(plane.normal, ray.origin)) / denom;
  return t > 0 ? t : null;
}

const at = (ray: Ray, t: number): Vec3 => add(ray.origin, scale(ray.dir, t));

/**
 * A move on the plane parallel to `support` through `grab`: `move(ray)` gives the transform that keeps the
 * grabbed point under the ray, or null when the ray misses the plane (or meets it past MAX_DRAG_DISTANCE).
 */
export class PlaneDrag {
  readonly plane: Plane;

  constructor(
    readonly start: Transform,
    readonly grab: Vec3,
    support: Plane,
  ) {
    const normal = normalize(support.normal);
    this.plane = { normal, offset: dot(normal, grab) };
  }

  move(ray: Ray): Transform | null {
    const t = rayPlane(ray, this.plane);
    if (t === null || t > MAX_DRAG_DISTANCE) return null;
    const delta = sub(at(ray, t), this.grab);
    // exactly in the plane (float drift along the normal would lift the object off its support)
    const off = dot(delta, this.plane.normal);
    return { ...this.start, translation: add(this.start.translation, sub(delta, scale(this.plane.normal, off))) };
  }
}

/**
 * `start` turned by `angle` radians about the axis `normal` through `pivot` (world): the object's points
 * p -> pivot + Rn (p - pivot), so x' = s (Rn R) x + pivot + Rn (t - pivot).
 */
export function rotateAbout(start: Transform, normal: Vec3, pivot: Vec3, angle: number): Transform {
  const rn = quatAxisAngle(normal, angle);
  return {
    translation: add(pivot, quatRotate(rn, sub(start.translation, pivot))),
    rotation: quatNormalize(quatMul(rn, start.rotation)),
    scale: start.scale,
  };
}

/** World point of an object-frame point. */
export function toWorld(t: Transform, p: Vec3): Vec3 {
  return add(t.translation, scale(quatRotate(t.rotation, p), t.scale));
}

/** The plane a drag without a support plane moves on: facing the camera, through the grabbed point. */
export function screenPlane(viewDir: Vec3, grab: Vec3): Plane {
  const normal = normalize(scale(viewDir, -1));
  return { normal, offset: dot(normal, grab) };
}

/** metres: an object without a support plane whose centre is this close to a wall hangs on it */
export const WALL_SNAP_DISTANCE = 0.5;

/**
 * The wall an object without a support plane hangs on (a picture, a TV): the scene's wall plane nearest
 * its centre, in front of it, within WALL_SNAP_DISTANCE and whose extent (grown by that distance) holds it.
 */
export function wallPlaneFor(centre: Vec3, planes: readonly { kind: string; normal: Vec3; offset: number; extent: { min: Vec3; max: Vec3 } }[]): Plane | null {
  let best: Plane | null = null;
  let bestD = WALL_SNAP_DISTANCE;
  for (const p of planes) {
    if (p.kind !== 'wall') continue;
    const d = dot(p.normal, centre) - p.offset; // > 0: in front of the wall (its normal points into the room)
    const inside = [0, 1, 2].every((a) => centre[a] >= p.extent.min[a] - WALL_SNAP_DISTANCE && centre[a] <= p.extent.max[a] + WALL_SNAP_DISTANCE);
    if (d >= -0.05 && d < bestD && inside) {
      best = { normal: p.normal, offset: p.offset };
      bestD = d;
    }
  }
  return best;
}
