/**
 * Picking: which object is under a pixel. The pixel's ray is tested against each object's bounds
 * (its Gaussians' centres +-3 sigma, in the object's frame), nearest first, then refined against the
 * object's Gaussians: a Gaussian is hit where the ray passes closest to its centre in the Gaussian's
 * own (whitened) metric, with response alpha * exp(-d^2 / 2) (the maximum of its density along the ray,
 * as ray-traced 3DGS evaluates it). The nearest hit with a response of at least PICK_MIN_RESPONSE wins.
 * `pickReference` tests every Gaussian of every object with no bounds: the fast path's slow reference.
 */
import { cameraToWorld, focalPixels, type CameraPose } from '../camera/camera';
import type { SplatData } from '../format/splats';
import type { Transform } from '../scene/scene';
import { dot, normalize, quatConjugate, quatRotate, scale, sub, type Vec3 } from './vec';

export interface Ray {
  origin: Vec3;
  /** unit length: t along it is metres in the world */
  dir: Vec3;
}

export interface Aabb {
  min: Vec3;
  max: Vec3;
}

export interface Pickable {
  id: string;
  transform: Transform;
  visible: boolean;
  /** the object's Gaussians in its own frame, once loaded */
  splats: SplatData | null;
  /** where its Gaussians reach in its frame (pickBounds), or the manifest's local_aabb before they load */
  bounds: Aabb;
}

export interface Pick {
  id: string;
  /** metres along the ray to the hit */
  t: number;
  /** the hit point, world */
  point: Vec3;
  /** the Gaussian hit (index into the object's splats), -1 for a bounds-only hit (splats not loaded) */
  gaussian: number;
}

/** alpha * exp(-d^2/2) a Gaussian must reach along the ray to count as hit: about what shows on screen */
export const PICK_MIN_RESPONSE = 0.1;
const SIGMAS = 3;

/** The world ray through canvas pixel (x, y) (device pixels, continuous: pixel i spans [i, i+1)). */
export function pixelRay(pose: CameraPose, x: number, y: number, width: number, height: number): Ray {
  const f = focalPixels(pose.fovY, height);
  const c: Vec3 = [(x - width / 2) / f, -(y - height / 2) / f, -1];
  return { origin: [...pose.position], dir: normalize(cameraToWorld(pose, c)) };
}

/** Slab test: the ray's [tNear, tFar] inside the box (tNear clamped to 0), or null when it misses. */
export function rayAabb(origin: Vec3, dir: Vec3, box: Aabb): [number, number] | null {
  let lo = 0;
  let hi = Infinity;
  for (let a = 0; a < 3; a++) {
    if (Math.abs(dir[a]) < 1e-12) {
      if (origin[a] < box.min[a] || origin[a] > box.max[a]) return null;
      continue;
    }
    let t0 = (box.min[a] - origin[a]) / dir[a];
    let t1 = (box.max[a] - origin[a]) / dir[a];
    if (t0 > t1) [t0, t1] = [t1, t0];
    lo = Math.max(lo, t0);
    hi = Math.min(hi, t1);
    if (lo > hi) return null;
  }
  return [lo, hi];
}

/** The world ray in an object's frame, p_local = R^T (p - t) / s; the ray parameter stays world metres. */
export function localRay(ray: Ray, transform: Transform): { origin: Vec3; dir: Vec3 } {
  const inv = quatConjugate(transform.rotation);
  return {
    origin: scale(quatRotate(inv, sub(ray.origin, transform.translation)), 1 / transform.scale),
    dir: scale(quatRotate(inv, ray.dir), 1 / transform.scale),
  };
}

/** The box holding every Gaussian of `s` out to 3 sigma along its largest axis (object frame). */
export function pickBounds(s: SplatData): Aabb {
  const min: Vec3 = [Infinity, Infinity, Infinity];
  const max: Vec3 = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < s.count; i++) {
    const r = SIGMAS * Math.max(s.scales[i * 3], s.scales[i * 3 + 1], s.scales[i * 3 + 2]);
    for (let a = 0; a < 3; a++) {
      min[a] = Math.min(min[a], s.positions[i * 3 + a] - r);
      max[a] = Math.max(max[a], s.positions[i * 3 + a] + r);
    }
  }
  return s.count > 0 ? { min, max } : { min: [0, 0, 0], max: [0, 0, 0] };
}

/**
 * Gaussian i of `s` against a ray in its frame: the ray parameter where the ray is closest to the centre
 * in the Gaussian's metric, and alpha * exp(-d^2/2) there.
 */
export function gaussianResponse(s: SplatData, i: number, origin: Vec3, dir: Vec3): { t: number; response: number } {
  const q: [number, number, number, number] = [s.rotations[i * 4], s.rotations[i * 4 + 1], s.rotations[i * 4 + 2], s.rotations[i * 4 + 3]];
  const inv = quatConjugate(q);
  const o = quatRotate(inv, [origin[0] - s.positions[i * 3], origin[1] - s.positions[i * 3 + 1], origin[2] - s.positions[i * 3 + 2]]);
  const d = quatRotate(inv, dir);
  // whiten: divide each axis by its standard deviation
  for (let a = 0; a < 3; a++) {
    const sd = Math.max(s.scales[i * 3 + a], 1e-9);
    o[a] /= sd;
    d[a] /= sd;
  }
  const dd = dot(d, d);
  const t = dd > 0 ? -dot(o, d) / dd : 0;
  const m2 = dot(o, o) - t * t * dd;
  return { t, response: s.alphas[i] * Math.exp(-0.5 * Math.max(m2, 0)) };
}

function hitGaussians(ray: Ray, obj: Pickable, nearest: number): Pick | null {
  const local = localRay(ray, obj.transform);
  const s = obj.splats!;
  let best: Pick | null = null;
  let bestT = nearest;
  for (let i = 0; i < s.count; i++) {
    const { t, response } = gaussianResponse(s, i, local.origin, local.dir);
    if (t > 0 && t < bestT && response >= PICK_MIN_RESPONSE) {
      bestT = t;
      best = { id: obj.id, t, point: [ray.origin[0] + t * ray.dir[0], ray.origin[1] + t * ray.dir[1], ray.origin[2] + t * ray.dir[2]], gaussian: i };
    }
  }
  return best;
}

function hitBounds(ray: Ray, obj: Pickable): Pick | null {
  const local = localRay(ray, obj.transform);
  const span = rayAabb(local.origin, local.dir, obj.bounds);
  if (!span) return null;
  const t = span[0];
  return { id: obj.id, t, point: [ray.origin[0] + t * ray.dir[0], ray.origin[1] + t * ray.dir[1], ray.origin[2] + t * ray.dir[2]], gaussian: -1 };
}

/** The nearest visible object under the ray: bounds first (nearest entry first), then that object's Gaussians. */
export function pick(ray: Ray, objects: readonly Pickable[]): Pick | null {
  const candidates: { obj: Pickable; near: number }[] = [];
  for (const obj of objects) {
    if (!obj.visible) continue;
    const local = localRay(ray, obj.transform);
    const span = rayAabb(local.origin, local.dir, obj.bounds);
    if (span) candidates.push({ obj, near: span[0] });
  }
  candidates.sort((a, b) => a.near - b.near);
  let best: Pick | null = null;
  let bestT = Infinity;
  for (const { obj, near } of candidates) {
    if (near >= bestT) break; // every later box starts behind the hit
    const hit = obj.splats ? hitGaussians(ray, obj, bestT) : hitBounds(ray, obj);
    if (hit && hit.t < bestT) {
      best = hit;
      bestT = hit.t;
    }
  }
  return best;
}

/** Slow reference: every Gaussian of every visible object, no bounds. */
export function pickReference(ray: Ray, objects: readonly Pickable[]): Pick | null {
  let best: Pick | null = null;
  for (const obj of objects) {
    if (!obj.visible || !obj.splats) continue;
    const hit: Pick | null = hitGaussians(ray, obj, best?.t ?? Infinity);
    if (hit) best = hit;
  }
  return best;
}
