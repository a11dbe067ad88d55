import { describe, expect, it } from 'vitest';
import { viewMatrix } from '../../camera/camera';
import { transformMatrix } from '../../scene/scene';
import { covariance6, radixSort, sortByDepth, sortReference, type SortInput, type SortModels } from './depth-sort';

function rng(seed: number) {
  let s = seed >>> 0;
  return () => ((s = (s * 1664525 + 1013904223) >>> 0) / 2 ** 32);
}

function scene(n: number, seed: number): { input: SortInput; models: SortModels } {
  const r = rng(seed);
  const positions = new Float32Array(n * 3).map(() => (r() - 0.5) * 20);
  const models = new Uint32Array(n).map(() => (r() < 0.7 ? 0 : r() < 0.5 ? 1 : 2));
  const alphas = new Float32Array(n).map(() => (r() < 0.05 ? 0.001 : r()));
  const matrices = new Float32Array(48);
  matrices.set(transformMatrix({ translation: [0, 0, 0], rotation: [0, 0, 0, 1], scale: 1 }), 0);
  matrices.set(transformMatrix({ translation: [1, -2, -3], rotation: [0, 0.3826834, 0, 0.9238795], scale: 1.4 }), 16);
  matrices.set(transformMatrix({ translation: [-4, 0, 2], rotation: [0.2, 0, 0.1, 0.97], scale: 0.5 }), 32);
  return { input: { positions, models, alphas, kept: null, count: n }, models: { matrices, visible: new Uint8Array([1, 1, 1]) } };
}

const view = viewMatrix({ position: [0.5, 0.2, 3], yaw: 20, pitch: -10, fovY: 60 });

describe('worker depth sort', () => {
  it.each([1, 17, 4099, 100_003])('32-bit keys give exactly the reference order (%i Gaussians)', (n) => {
    const { input, models } = scene(n, n);
    const got = sortByDepth(input, models, view, 0.05, 32);
    const want = sortReference(input, models, view, 0.05);
    expect(got.count).toBe(want.length);
    expect(Array.from(got.order.subarray(0, got.count))).toEqual(want);
  });

  it('culls hidden models, faint Gaussians, budget-dropped ones and those behind the near plane', () => {
    const { input, models } = scene(5000, 3);
    const all = sortByDepth(input, models, view, 0.05).count;
    models.visible[1] = 0;
    const kept = new Uint8Array(5000).fill(1);
    kept.fill(0, 0, 100);
    const got = sortByDepth({ ...input, kept }, models, view, 0.05);
    const want = sortReference({ ...input, kept }, models, view, 0.05);
    expect(Array.from(got.order)).toEqual(want);
    expect(got.count).toBeLessThan(all);
    for (const i of got.order) {
      expect(input.models[i]).not.toBe(1);
      expect(i).toBeGreaterThanOrEqual(100);
      expect(input.alphas[i]).toBeGreaterThan(1 / 255);
    }
    // behind the camera: roughly half the cube is behind a camera at its middle looking along -Z
    const mid = viewMatrix({ position: [0, 0, 0], yaw: 0, pitch: 0, fovY: 60 });
    const inFront = sortByDepth(input, models, mid, 0.05);
    expect(Array.from(inFront.order)).toEqual(sortReference(input, models, mid, 0.05));
    expect(inFront.count).toBeGreaterThan(0);
    expect(inFront.count).toBeLessThan(got.count);
  });

  it('16-bit keys: the same Gaussians, ordered far to near within one quantisation step', () => {
    const { input, models } = scene(20_000, 9);
    const got = sortByDepth(input, models, view, 0.05, 16);
    const want = sortReference(input, models, view, 0.05);
    expect(new Set(got.order)).toEqual(new Set(want));
    // each Gaussian's distance from the camera (the sort key), as the reference computes it
    const z = (i: number) => {
      const m = models.matrices.subarray(input.models[i] * 16);
      const p = [0, 1, 2].map((r) => m[r] * input.positions[i * 3] + m[4 + r] * input.positions[i * 3 + 1] + m[8 + r] * input.positions[i * 3 + 2] + m[12 + r]);
      return Math.hypot(...[0, 1, 2].map((r) => view[r] * p[0] + view[4 + r] * p[1] + view[8 + r] * p[2] + view[12 + r]));
    };
    const zs = want.map(z);
    const step = (zs[0] - zs[zs.length - 1]) / 65535;
    let inversions = 0;
    for (let k = 1; k < got.count; k++) {
      const d = z(got.order[k]) - z(got.order[k - 1]);
      expect(d).toBeLessThanOrEqual(step * 1.001); // never out of order by more than a step
      if (d > 0) inversions++;
    }
    expect(inversions).toBeLessThan(got.count * 0.2);
    const exact = sortByDepth(input, models, view, 0.05, 32);
    expect(exact.count).toBe(got.count);
  });

  it('orders by distance from the camera, not view z: the same order whichever way the camera turns', () => {
    // B straight ahead 2.0 m away, A 1.95 m down the view but 2.04 m away: by view z A would be nearer
    const positions = new Float32Array([0.6, 0, -1.95, 0, 0, -2.0]);
    const input: SortInput = { positions, models: new Uint32Array(2), alphas: new Float32Array([0.9, 0.9]), kept: null, count: 2 };
    const one: SortModels = { matrices: transformMatrix({ translation: [0, 0, 0], rotation: [0, 0, 0, 1], scale: 1 }) as Float32Array, visible: new Uint8Array([1]) };
    for (const yaw of [0, -17, 10]) {
      const v = viewMatrix({ position: [0, 0, 0], yaw, pitch: 0, fovY: 60 });
      expect(Array.from(sortByDepth(input, one, v, 0.05).order)).toEqual([0, 1]); // back to front: A (2.04 m), then B
      expect(sortReference(input, one, v, 0.05)).toEqual([0, 1]);
    }
    // a random scene seen from one point in two directions: one order (up to the cull of what is behind)
    const { input: many, models } = scene(4000, 11);
    const turned = [viewMatrix({ position: [0.5, 0.2, 3], yaw: 20, pitch: -10, fovY: 60 }), viewMatrix({ position: [0.5, 0.2, 3], yaw: 75, pitch: 30, fovY: 60 })];
    const [a, b] = turned.map((v) => Array.from(sortByDepth(many, models, v, 0.05).order));
    const both = new Set(a.filter((i) => b.includes(i)));
    expect(both.size).toBeGreaterThan(500);
    expect(a.filter((i) => both.has(i))).toEqual(b.filter((i) => both.has(i)));
  });

  it('radix sort is stable and sorts ascending', () => {
    const r = rng(5);
    const keys = new Uint32Array(3000).map(() => Math.floor(r() * 50) * 0x10001);
    const values = new Uint32Array(3000).map((_, i) => i);
    const out = radixSort(keys, values, 32);
    for (let k = 1; k < out.length; k++) {
      const [a, b] = [keys[out[k - 1]], keys[out[k]]];
      expect(a < b || (a === b && out[k - 1] < out[k])).toBe(true);
    }
  });
});

describe('covariance6 (gl-matrix fromQuat)', () => {
  it('is R S S R^T with R written out from the normalised quaternion (any length; zero is no turn)', () => {
    const r = rng(3);
    const out = new Float32Array(6);
    for (let k = 0; k < 200; k++) {
      const q = k === 0 ? [0, 0, 0, 0] : [r() - 0.5, r() - 0.5, r() - 0.5, r() - 0.5].map((v) => v * 3);
      const s = [r() + 0.01, r() * 2 + 0.01, r() * 0.1 + 0.01];
      covariance6(s, q, out, 0);
      const n = Math.hypot(...q) || 1;
      const [x, y, z, w] = q.map((v) => v / n);
      const rm = [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
      ];
      const e = (i: number, j: number) => [0, 1, 2].reduce((a, c) => a + rm[i * 3 + c] * rm[j * 3 + c] * s[c] * s[c], 0);
      const want = [e(0, 0), e(0, 1), e(0, 2), e(1, 1), e(1, 2), e(2, 2)];
      const big = Math.max(...s) ** 2;
      want.forEach((v, i) => expect(Math.abs(out[i] - v) / big).toBeLessThan(1e-6));
    }
  });
});
