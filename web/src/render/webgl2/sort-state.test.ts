import { describe, expect, it } from 'vitest';
import { viewMatrix } from '../../camera/camera';
import { transformMatrix } from '../../scene/scene';
import { sortReference } from './depth-sort';
import { SortState } from './sort-state';
import { budgetReference, splatScores } from './splat-budget';

function rng(seed: number) {
  let s = seed >>> 0;
  return () => ((s = (s * 1664525 + 1013904223) >>> 0) / 2 ** 32);
}

function file(n: number, seed: number) {
  const r = rng(seed);
  return {
    positions: new Float32Array(n * 3).map(() => (r() - 0.5) * 10),
    scales: new Float32Array(n * 3).map(() => Math.exp(-5 + 3 * r())),
    alphas: new Float32Array(n).map(() => 0.02 + 0.98 * r()),
    rotations: new Float32Array(n * 4).map(() => r() - 0.5),
  };
}

const models = (scale: number, tx = 0) => {
  const m = new Float32Array(32);
  m.set(transformMatrix({ translation: [0, 0, 0], rotation: [0, 0, 0, 1], scale: 1 }), 0);
  m.set(transformMatrix({ translation: [tx, 0, -2], rotation: [0, 0.2588, 0, 0.9659], scale }), 16);
  return m;
};

describe('sort worker state', () => {
  it('after a compaction (a file released) it sorts exactly as a state given only the live files', () => {
    const [a, b, c] = [file(500, 11), file(300, 12), file(400, 13)];
    const compacted = new SortState();
    const fresh = new SortState();
    for (const st of [compacted, fresh]) {
      st.setModels(models(1.5, 0.4), new Uint8Array([1, 1]));
      st.setBudget(650);
    }
    compacted.addSplats(0, 0, a.positions, a.scales, a.rotations, a.alphas);
    compacted.addSplats(500, 1, b.positions, b.scales, b.rotations, b.alphas);
    compacted.addSplats(800, 1, c.positions, c.scales, c.rotations, c.alphas);
    const view = viewMatrix({ position: [0.3, 0.1, 5], yaw: 12, pitch: -4, fovY: 60 });
    compacted.sort(view, 0.05, 32); // the budget chosen once with b among them
    compacted.compact(Uint32Array.from([0, 0, 500, 800, 500, 400]), 900); // b (500..800) released
    fresh.addSplats(0, 0, a.positions, a.scales, a.rotations, a.alphas);
    fresh.addSplats(500, 1, c.positions, c.scales, c.rotations, c.alphas);
    const got = compacted.sort(view, 0.05, 32);
    const want = fresh.sort(view, 0.05, 32);
    expect(compacted.count).toBe(900);
    expect(got.count).toBe(want.count);
    expect(Array.from(got.order.subarray(0, got.count))).toEqual(Array.from(want.order.subarray(0, want.count)));
    expect(compacted.kept).toBe(650); // the budget chosen again without the released file
  });

  it('applies the budget once per load, not per frame; again when files arrive, the budget or a scale changes', () => {
    const s = new SortState();
    const a = file(3000, 1);
    const b = file(2000, 2);
    s.setModels(models(1), new Uint8Array([1, 1]));
    s.setBudget(4000);
    s.addSplats(0, 0, a.positions, a.scales, a.rotations, a.alphas);
    for (let yaw = 0; yaw < 50; yaw += 5) s.sort(viewMatrix({ position: [0, 0, 6], yaw, pitch: 0, fovY: 60 }), 0.05, 32);
    expect(s.budgetRuns).toBe(1);
    expect(s.kept).toBe(3000);
    s.addSplats(3000, 1, b.positions, b.scales, b.rotations, b.alphas);
    const view = viewMatrix({ position: [0, 0, 6], yaw: 10, pitch: 0, fovY: 60 });
    s.sort(view, 0.05, 32);
    s.sort(view, 0.05, 32);
    expect(s.budgetRuns).toBe(2);
    expect(s.kept).toBe(4000);
    s.setModels(models(1, 0.5), new Uint8Array([1, 1])); // moved, same scale
    s.sort(view, 0.05, 32);
    expect(s.budgetRuns).toBe(2);
    s.setModels(models(2, 0.5), new Uint8Array([1, 1])); // scaled
    s.sort(view, 0.05, 32);
    expect(s.budgetRuns).toBe(3);
    s.setBudget(4000);
    s.sort(view, 0.05, 32);
    expect(s.budgetRuns).toBe(3);
  });

  it('orders exactly the budget-kept Gaussians, as the references choose and sort them', () => {
    const s = new SortState();
    const a = file(3000, 3);
    const b = file(2000, 4);
    const m = models(1.5, 0.3);
    s.setModels(m, new Uint8Array([1, 1]));
    s.setBudget(3500);
    s.addSplats(0, 0, a.positions, a.scales, a.rotations, a.alphas);
    s.addSplats(3000, 1, b.positions, b.scales, b.rotations, b.alphas);
    const view = viewMatrix({ position: [0.2, 0.5, 7], yaw: -8, pitch: 4, fovY: 60 });
    const got = s.sort(view, 0.05, 32);
    // the references: all scores with each model's scale, top 3500, then the depth sort of those
    const cat = (x: Float32Array, y: Float32Array) => Float32Array.of(...x, ...y);
    const modelOf = Uint32Array.from({ length: 5000 }, (_, i) => (i < 3000 ? 0 : 1));
    const kept = budgetReference(splatScores(cat(a.scales, b.scales), cat(a.alphas, b.alphas), modelOf, [1, 1.5], 5000), 3500);
    const want = sortReference({ positions: cat(a.positions, b.positions), models: modelOf, alphas: cat(a.alphas, b.alphas), kept, count: 5000 }, { matrices: m, visible: new Uint8Array([1, 1]) }, view, 0.05);
    expect(Array.from(got.order)).toEqual(want);
  });

  it('counts only shown models against the budget (levels of detail hide and show whole models)', () => {
    const s = new SortState();
    const fine = file(3000, 5);
    const coarse = file(400, 6);
    s.setModels(models(1), new Uint8Array([0, 1])); // the fine level hidden, the coarse one shown
    s.setBudget(1000);
    s.addSplats(0, 0, fine.positions, fine.scales, fine.rotations, fine.alphas);
    s.addSplats(3000, 1, coarse.positions, coarse.scales, coarse.rotations, coarse.alphas);
    const view = viewMatrix({ position: [0, 0, 6], yaw: 0, pitch: 0, fovY: 60 });
    s.sort(view, 0.05, 32);
    expect(s.kept).toBe(400); // under the budget: nothing of the shown level dropped
    s.setModels(models(1), new Uint8Array([1, 0])); // switched: the budget is chosen again, over the fine level
    const got = s.sort(view, 0.05, 32);
    expect(s.budgetRuns).toBe(2);
    expect(s.kept).toBe(1000);
    expect(Array.from(got.order.subarray(0, got.count)).every((i) => i < 3000)).toBe(true);
  });
});
