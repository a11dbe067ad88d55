import { describe, expect, it } from 'vitest';
import { cameraRotation, toCameraFrame, type CameraPose } from '../camera/camera';
import { allocSplats, type SplatData } from '../format/splats';
import { transformMatrix, type Transform } from '../scene/scene';
import { gaussianResponse, pick, pickBounds, pickReference, pixelRay, rayAabb, PICK_MIN_RESPONSE, type Pickable } from './picking';
import { projectCamera } from './highlight';
import { quatAxisAngle, type Vec3 } from './vec';

/** A small deterministic generator (mulberry32). */
function rng(seed: number): () => number {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

function blob(n: number, seed: number, spread: number): SplatData {
  const r = rng(seed);
  const s = allocSplats(n, 0);
  for (let i = 0; i < n; i++) {
    for (let a = 0; a < 3; a++) {
      s.positions[i * 3 + a] = (r() * 2 - 1) * spread;
      s.scales[i * 3 + a] = 0.01 + 0.05 * r();
    }
    const q = [r() - 0.5, r() - 0.5, r() - 0.5, r() - 0.5];
    const n2 = Math.hypot(...q);
    for (let k = 0; k < 4; k++) s.rotations[i * 4 + k] = q[k] / n2;
    s.alphas[i] = 0.2 + 0.8 * r();
  }
  return s;
}

const apply = (m: Float32Array, p: Vec3): Vec3 => [0, 1, 2].map((r) => m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r]) as Vec3;

describe('pixelRay', () => {
  it('passes through the pixel a world point projects to (the rasterisers\' projection)', () => {
    const pose: CameraPose = { position: [0.3, -0.2, 1], yaw: 25, pitch: -10, fovY: 55 };
    const p: Vec3 = [1.2, -0.8, -3.5];
    const [x, y] = projectCamera(toCameraFrame(pose, p), 240 / 2 / Math.tan((55 * Math.PI) / 360), 320, 240);
    const ray = pixelRay(pose, x, y, 320, 240);
    const d = [0, 1, 2].map((a) => p[a] - pose.position[a]);
    const len = Math.hypot(...d);
    ray.dir.forEach((v, a) => expect(v).toBeCloseTo(d[a] / len, 9));
    // the centre pixel looks straight ahead: -Z of the camera
    const r = cameraRotation(pose);
    const centre = pixelRay(pose, 160, 120, 320, 240);
    [-r[2], -r[5], -r[8]].forEach((v, a) => expect(centre.dir[a]).toBeCloseTo(v, 12));
  });
});

describe('rayAabb', () => {
  const box = { min: [-1, -1, -1] as Vec3, max: [1, 2, 1] as Vec3 };
  it('enters and leaves where the slabs say', () => {
    expect(rayAabb([0, 0, 5], [0, 0, -1], box)).toEqual([4, 6]);
    expect(rayAabb([0, 1.5, 0], [1, 0, 0], box)).toEqual([0, 1]); // from inside
    expect(rayAabb([0, 3, 5], [0, 0, -1], box)).toBeNull(); // above
    expect(rayAabb([0, 0, 5], [0, 0, 1], box)).toBeNull(); // pointing away
    expect(rayAabb([5, 0, 5], [-Math.SQRT1_2, 0, -Math.SQRT1_2], box)?.[0]).toBeCloseTo(4 * Math.SQRT2, 12);
  });
});

describe('gaussianResponse', () => {
  it('is the maximum of alpha * exp(-d^2/2) along the ray (checked by sampling the ray densely)', () => {
    const s = blob(40, 3, 0.3);
    const r = rng(9);
    for (let i = 0; i < s.count; i++) {
      const origin: Vec3 = [r() * 2 - 1, r() * 2 - 1, 2];
      const target: Vec3 = [s.positions[i * 3] + 0.05 * (r() - 0.5), s.positions[i * 3 + 1] + 0.05 * (r() - 0.5), s.positions[i * 3 + 2]];
      const d = target.map((v, a) => v - origin[a]) as Vec3;
      const len = Math.hypot(...d);
      const dir = d.map((v) => v / len) as Vec3;
      const got = gaussianResponse(s, i, origin, dir);
      // reference: the density at points along the ray, from the full covariance R S S^T R^T
      const m = transformMatrix({ translation: [0, 0, 0], rotation: [s.rotations[i * 4], s.rotations[i * 4 + 1], s.rotations[i * 4 + 2], s.rotations[i * 4 + 3]], scale: 1 });
      const density = (t: number) => {
        const p = [0, 1, 2].map((a) => origin[a] + t * dir[a] - s.positions[i * 3 + a]);
        // local coordinates: R^T p, then divide by the scales
        const l = [0, 1, 2].map((c) => (m[c * 4] * p[0] + m[c * 4 + 1] * p[1] + m[c * 4 + 2] * p[2]) / s.scales[i * 3 + c]);
        return s.alphas[i] * Math.exp(-0.5 * (l[0] ** 2 + l[1] ** 2 + l[2] ** 2));
      };
      let bestT = 0;
      let best = -1;
      for (let t = 0; t < 2 * len; t += len / 20000) {
        const v = density(t);
        if (v > best) [best, bestT] = [v, t];
      }
      expect(got.response).toBeCloseTo(best, 5);
      expect(Math.abs(got.t - bestT)).toBeLessThan(len / 5000);
    }
  });
});

describe('pick', () => {
  const pose: CameraPose = { position: [0, 0.2, 2], yaw: 0, pitch: -4, fovY: 60 };
  function objects(seed: number, count: number): Pickable[] {
    const r = rng(seed);
    return Array.from({ length: count }, (_, k) => {
      const splats = blob(150, seed * 100 + k, 0.25);
      const transform: Transform = {
        translation: [(r() * 2 - 1) * 1.2, (r() * 2 - 1) * 0.8, -1 - 4 * r()],
        rotation: quatAxisAngle([r() - 0.5, r() - 0.5, r() - 0.5], 6 * r()),
        scale: 0.5 + r(),
      };
      return { id: `obj-${k}`, transform, visible: k !== 3, splats, bounds: pickBounds(splats) };
    });
  }

  it('agrees with the brute-force reference on every pixel of a 64x48 view of 12 overlapping objects', () => {
    const objs = objects(4, 12);
    let hits = 0;
    for (let y = 0; y < 48; y++) {
      for (let x = 0; x < 64; x++) {
        const ray = pixelRay(pose, x + 0.5, y + 0.5, 64, 48);
        const fast = pick(ray, objs);
        const slow = pickReference(ray, objs);
        expect(fast?.id ?? null).toBe(slow?.id ?? null);
        expect(fast?.gaussian ?? -1).toBe(slow?.gaussian ?? -1);
        if (fast) {
          hits++;
          expect(fast.t).toBeCloseTo(slow!.t, 9);
          expect(fast.id).not.toBe('obj-3'); // hidden objects are not picked
        }
      }
    }
    expect(hits).toBeGreaterThan(200); // the test covers many hits, and misses too
    expect(hits).toBeLessThan(64 * 48);
  });

  it('picks the nearer of two objects on one line of sight, and the hit lies on a Gaussian of it', () => {
    const splats = blob(200, 1, 0.2);
    const near: Pickable = { id: 'near', transform: { translation: [0, 0, -2], rotation: [0, 0, 0, 1], scale: 1 }, visible: true, splats, bounds: pickBounds(splats) };
    const far: Pickable = { ...near, id: 'far', transform: { translation: [0, 0, -5], rotation: [0, 0, 0, 1], scale: 1 } };
    const ray = { origin: [0, 0, 0] as Vec3, dir: [0, 0, -1] as Vec3 };
    const hit = pick(ray, [far, near])!;
    expect(hit.id).toBe('near');
    const g = hit.gaussian;
    const world = apply(transformMatrix(near.transform), [splats.positions[g * 3], splats.positions[g * 3 + 1], splats.positions[g * 3 + 2]]);
    expect(Math.abs(world[2] - hit.point[2])).toBeLessThan(0.2); // the Gaussian's depth, within its extent
    expect(gaussianResponse(splats, g, [0, 0, 2], [0, 0, -1]).response).toBeGreaterThanOrEqual(PICK_MIN_RESPONSE);
    expect(pick(ray, [{ ...near, visible: false }, far])!.id).toBe('far');
    expect(pick({ origin: [0, 3, 0], dir: [0, 0, -1] }, [near, far])).toBeNull();
  });

  it('an object whose splats have not arrived is picked by its manifest bounds', () => {
    const obj: Pickable = { id: 'box', transform: { translation: [0, -1, -3], rotation: [0, 0, 0, 1], scale: 2 }, visible: true, splats: null, bounds: { min: [-0.5, 0, -0.5], max: [0.5, 1, 0.5] } };
    const hit = pick({ origin: [0, 0, 0], dir: [0, 0, -1] }, [obj])!;
    expect(hit.gaussian).toBe(-1);
    expect(hit.t).toBeCloseTo(2, 12); // scale 2: the box's front face is at z = -3 + 1
  });
});
