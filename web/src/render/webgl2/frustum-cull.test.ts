import { describe, expect, it } from 'vitest';
import { focalPixels, viewMatrix, type CameraPose } from '../../camera/camera';
import { projectGaussian } from '../ewa-reference';
import { covariance6, sortByDepth, sortReference, type CullFrustum, type SortModels } from './depth-sort';

function rng(seed: number) {
  let s = seed >>> 0;
  return () => ((s = (s * 1664525 + 1013904223) >>> 0) / 2 ** 32);
}

const identity: SortModels = { matrices: new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]), visible: new Uint8Array([1]) };

function frustum(pose: CameraPose, width: number, height: number): CullFrustum {
  const f = focalPixels(pose.fovY, height);
  return { view: viewMatrix(pose), fx: f, fy: f, cx: width / 2, cy: height / 2, width, height };
}

/** The vertex shader's (and the reference rasteriser's) test: does the Gaussian's 3-sigma box touch the image? */
function onScreen(p: number[], s: number[], q: number[], pose: CameraPose, w: number, h: number): boolean {
  const g = projectGaussian(p, s, q, pose, w, h);
  if (!g.visible) return false;
  const [a, b, c] = g.cov;
  if (!(a * c - b * b > 1e-12)) return false;
  const lambda = 0.5 * (a + c) + Math.sqrt(Math.max(0.25 * (a - c) * (a - c) + b * b, 0));
  const r = Math.ceil(3 * Math.sqrt(lambda));
  return g.mean[0] + r > 0 && g.mean[0] - r < w && g.mean[1] + r > 0 && g.mean[1] - r < h;
}

describe('the worker frustum cull', () => {
  it('never drops a Gaussian the EWA projection puts on screen (random scenes, poses, anisotropic scales)', () => {
    const r = rng(11);
    let kept = 0;
    let onscreen = 0;
    let total = 0;
    for (let trial = 0; trial < 12; trial++) {
      const n = 4000;
      const positions = new Float32Array(n * 3).map(() => (r() - 0.5) * 16);
      const scales = new Float32Array(n * 3).map(() => Math.exp(-5 + 5 * r()) * (r() < 0.2 ? 8 : 1));
      const rotations = new Float32Array(n * 4).map(() => r() - 0.5);
      const covariances = new Float32Array(n * 6);
      for (let i = 0; i < n; i++) covariance6(scales.subarray(i * 3, i * 3 + 3), rotations.subarray(i * 4, i * 4 + 4), covariances, i * 6);
      const pose: CameraPose = { position: [(r() - 0.5) * 4, (r() - 0.5) * 2, 4 + r() * 4], yaw: (r() - 0.5) * 60, pitch: (r() - 0.5) * 40, fovY: 40 + r() * 60 };
      const [w, h] = [trial % 2 ? 320 : 200, trial % 2 ? 180 : 240];
      const input = { positions, models: new Uint32Array(n), alphas: new Float32Array(n).fill(0.5), kept: null, covariances, count: n };
      const got = new Set(sortByDepth(input, identity, viewMatrix(pose), 0.05, 32, [frustum(pose, w, h)]).order);
      for (let i = 0; i < n; i++) {
        total++;
        if (got.has(i)) kept++;
        const p = [positions[i * 3], positions[i * 3 + 1], positions[i * 3 + 2]];
        if (!onScreen(p, [scales[i * 3], scales[i * 3 + 1], scales[i * 3 + 2]], [rotations[i * 4], rotations[i * 4 + 1], rotations[i * 4 + 2], rotations[i * 4 + 3]], pose, w, h)) continue;
        onscreen++;
        expect(got.has(i), `Gaussian ${i} (trial ${trial}) is on screen but culled`).toBe(true);
      }
      // and the same culling as the slow path states it
      expect(Array.from(sortByDepth(input, identity, viewMatrix(pose), 0.05, 32, [frustum(pose, w, h)]).order)).toEqual(sortReference(input, identity, viewMatrix(pose), 0.05, [frustum(pose, w, h)]));
    }
    // and it is tight: it keeps little more than what is on screen (its 2 px margin), far fewer than all
    console.log(`frustum cull: ${kept} of ${total} kept, ${onscreen} on screen by the EWA reference`);
    expect(kept).toBeGreaterThanOrEqual(onscreen);
    expect(kept).toBeLessThan(onscreen * 1.05);
    expect(kept).toBeLessThan(total * 0.6);
  });

  it('keeps what either eye sees: two frusta are their union', () => {
    const r = rng(3);
    const n = 3000;
    const positions = new Float32Array(n * 3).map(() => (r() - 0.5) * 12);
    const covariances = new Float32Array(n * 6);
    for (let i = 0; i < n; i++) covariance6([0.01, 0.02, 0.01], [0, 0, 0, 1], covariances, i * 6);
    const input = { positions, models: new Uint32Array(n), alphas: new Float32Array(n).fill(0.5), kept: null, covariances, count: n };
    const left: CameraPose = { position: [0, 0, 5], yaw: -40, pitch: 0, fovY: 60 };
    const right: CameraPose = { position: [0, 0, 5], yaw: 40, pitch: 0, fovY: 60 };
    const centre = viewMatrix({ position: [0, 0, 5], yaw: 0, pitch: 0, fovY: 60 });
    const a = new Set(sortByDepth(input, identity, centre, 0.05, 32, [frustum(left, 200, 200)]).order);
    const b = new Set(sortByDepth(input, identity, centre, 0.05, 32, [frustum(right, 200, 200)]).order);
    const both = new Set(sortByDepth(input, identity, centre, 0.05, 32, [frustum(left, 200, 200), frustum(right, 200, 200)]).order);
    expect(both).toEqual(new Set([...a, ...b]));
    expect(a.size).toBeGreaterThan(0);
    expect(b.size).toBeGreaterThan(0);
  });
});
