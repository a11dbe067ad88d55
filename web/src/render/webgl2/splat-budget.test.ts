import { describe, expect, it } from 'vitest';
import { budgetMask, budgetReference, splatScores } from './splat-budget';

function rng(seed: number) {
  let s = seed >>> 0;
  return () => ((s = (s * 1664525 + 1013904223) >>> 0) / 2 ** 32);
}

describe('splat budget', () => {
  it.each([[10, 20], [1000, 999], [1000, 1], [50_000, 12_345], [50_000, 0]])('keeps exactly the reference set (%i Gaussians, budget %i)', (n, budget) => {
    const r = rng(n + budget);
    // quantised scores: many ties, as SPZ's 8-bit scales and opacities give
    const scales = new Float32Array(n * 3).map(() => Math.exp(-6 + Math.round(r() * 40) / 8));
    const alphas = new Float32Array(n).map(() => Math.round(r() * 255) / 255);
    const scores = splatScores(scales, alphas, new Uint32Array(n), [1], n);
    const got = budgetMask(scores, budget);
    expect(Array.from(got)).toEqual(Array.from(budgetReference(scores, budget)));
    expect(got.reduce((s, v) => s + v, 0)).toBe(Math.min(n, budget));
  });

  it('drops the smallest and least opaque first', () => {
    // 0: big + opaque, 1: big + faint, 2: tiny + opaque, 3: medium, 4: a needle (one long axis, two tiny)
    const scales = new Float32Array([0.5, 0.5, 0.1, 0.5, 0.5, 0.5, 0.001, 0.001, 0.001, 0.1, 0.1, 0.1, 1, 0.001, 0.001]);
    const alphas = new Float32Array([0.9, 0.02, 0.9, 0.5, 0.9]);
    const scores = splatScores(scales, alphas, new Uint32Array(5), [1], 5);
    expect(Array.from(budgetMask(scores, 3))).toEqual([1, 1, 0, 1, 0]);
    expect(Array.from(budgetMask(scores, 1))).toEqual([1, 0, 0, 0, 0]);
  });

  it("counts a model's scale: the same Gaussian in an object scaled 3x scores 9x", () => {
    const scales = new Float32Array([0.1, 0.2, 0.3, 0.1, 0.2, 0.3]);
    const alphas = new Float32Array([0.5, 0.5]);
    const scores = new Float32Array(splatScores(scales, alphas, new Uint32Array([0, 1]), [1, 3], 2).buffer);
    expect(scores[1] / scores[0]).toBeCloseTo(9, 5);
    expect(scores[0]).toBeCloseTo(0.5 * 0.3 * 0.2, 6);
  });
});
