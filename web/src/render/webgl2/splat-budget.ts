/**
 * The splat budget: when a scene holds more Gaussians than the budget, keep the `budget` that contribute
 * most and drop the smallest / least opaque first. A Gaussian's score is opacity x its largest
 * cross-section (the product of its two largest world-space standard deviations, the model's uniform
 * scale included): a faint speck scores low, a large opaque splat high. Computed once per load (the sort
 * worker reruns it when files arrive or the budget changes), never per frame.
 *
 * Selection is exact and O(N): a histogram over the high 16 bits of the (positive) float scores finds the
 * bucket holding the cut, a second over that bucket's low 16 bits finds the cut score, and ties at the
 * cut go to the lower index. budgetReference states the same rule with a full sort.
 */

/** Spark's guidance for Meta Quest 3 at 72 fps is at most 1M splats; untested here on a headset. */
export const DEFAULT_SPLAT_BUDGET = 1_000_000;

const f32 = new Float32Array(1);
const u32 = new Uint32Array(f32.buffer);

/** [N] score bits (uint32 ordering = float ordering, scores are >= 0). `modelScale[m]`: model m's uniform scale. */
export function splatScores(scales: Float32Array, alphas: Float32Array, models: Uint32Array, modelScale: ArrayLike<number>, count: number): Uint32Array {
  const out = new Uint32Array(count);
  for (let i = 0; i < count; i++) {
    const a = scales[i * 3];
    const b = scales[i * 3 + 1];
    const c = scales[i * 3 + 2];
    const largest = Math.max(a, b, c);
    const middle = a + b + c - largest - Math.min(a, b, c);
    const s = modelScale[models[i]];
    const cross = largest * middle;
    f32[0] = Math.max(0, alphas[i]) * cross * s * s;
    out[i] = u32[0];
  }
  return out;
}

/** 1 = kept. Keeps everything when count <= budget. */
export function budgetMask(scores: Uint32Array, budget: number): Uint8Array {
  const n = scores.length;
  const kept = new Uint8Array(n);
  if (n <= budget) return kept.fill(1);
  if (budget <= 0) return kept;
  // the cut score t: `budget` scores are >= t counting ties at t in index order
  const high = new Uint32Array(1 << 16);
  for (let i = 0; i < n; i++) high[scores[i] >>> 16]++;
  let above = 0; // scores in buckets above the cut bucket
  let bucket = 0xffff;
  for (; bucket >= 0; bucket--) {
    if (above + high[bucket] >= budget) break;
    above += high[bucket];
  }
  const low = new Uint32Array(1 << 16);
  for (let i = 0; i < n; i++) if (scores[i] >>> 16 === bucket) low[scores[i] & 0xffff]++;
  let lowCut = 0xffff;
  for (; lowCut >= 0; lowCut--) {
    if (above + low[lowCut] >= budget) break;
    above += low[lowCut];
  }
  const cut = ((bucket << 16) | lowCut) >>> 0;
  let ties = budget - above; // how many scores equal to the cut are kept, lowest index first
  for (let i = 0; i < n; i++) {
    if (scores[i] > cut) kept[i] = 1;
    else if (scores[i] === cut && ties > 0) {
      kept[i] = 1;
      ties--;
    }
  }
  return kept;
}

/** The slow reference: sort by score (highest first, ties by index), keep the first `budget`. */
export function budgetReference(scores: Uint32Array, budget: number): Uint8Array {
  const idx = Array.from(scores.keys()).sort((a, b) => scores[b] - scores[a] || a - b);
  const kept = new Uint8Array(scores.length);
  for (const i of idx.slice(0, Math.max(0, budget))) kept[i] = 1;
  return kept;
}
