/**
 * CPU reference of the GPU radix sort: the same stable LSD passes of RADIX_BITS over u32 keys,
 * carrying a u32 value per key. Used by tests (vitest against Array.prototype.sort, e2e against the GPU).
 */
import { PASSES, RADIX, RADIX_BITS } from './radix-sort';

export function radixSortReference(keys: Uint32Array, values: Uint32Array): { keys: Uint32Array; values: Uint32Array } {
  if (keys.length !== values.length) throw new Error(`${keys.length} keys but ${values.length} values`);
  let k = Uint32Array.from(keys);
  let v = Uint32Array.from(values);
  let k2 = new Uint32Array(k.length);
  let v2 = new Uint32Array(v.length);
  const counts = new Uint32Array(RADIX);
  for (let p = 0; p < PASSES; p++) {
    const shift = p * RADIX_BITS;
    counts.fill(0);
    for (let i = 0; i < k.length; i++) counts[(k[i] >>> shift) & (RADIX - 1)]++;
    let sum = 0;
    for (let d = 0; d < RADIX; d++) {
      const c = counts[d];
      counts[d] = sum;
      sum += c;
    }
    for (let i = 0; i < k.length; i++) {
      const dst = counts[(k[i] >>> shift) & (RADIX - 1)]++;
      k2[dst] = k[i];
      v2[dst] = v[i];
    }
    [k, k2] = [k2, k];
    [v, v2] = [v2, v];
  }
  return { keys: k, values: v };
}

/** Keys whose ascending order is back-to-front: far (large distance from the camera, > 0) first. */
export function depthKey(z: number): number {
  const f = new Float32Array([z]);
  return ~new Uint32Array(f.buffer)[0] >>> 0;
}
