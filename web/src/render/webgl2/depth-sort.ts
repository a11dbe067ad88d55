/**
 * The WebGL2 path's depth sort, pure (the sort worker runs it; vitest checks it against sortReference).
 * Per Gaussian: view depth z = -(row 2 of view * model) . (x, y, z, 1), culled when z <= near, its model is
 * hidden, its opacity is at most 1/255 or the splat budget dropped it; the rest are ordered back to front
 * (far first) by an LSD radix sort over 16-bit digits: 32-bit keys (the float bits of z, flipped: positive
 * floats order as their bits) take two counting passes, 16-bit keys (z quantised over this frame's depth
 * range) one. Both are stable, so equal keys keep index order, as the reference does.
 */

export type KeyBits = 16 | 32;

export interface SortInput {
  /** [N*3] model-space positions */
  positions: Float32Array;
  /** [N] model index per Gaussian */
  models: Uint32Array;
  /** [N] opacity */
  alphas: Float32Array;
  /** [N] 1 = kept by the splat budget (null: all kept) */
  kept: Uint8Array | null;
  count: number;
}

export interface SortModels {
  /** [M*16] model -> world, column-major */
  matrices: Float32Array;
  /** [M] 0 hides the model */
  visible: Uint8Array;
}

export const ALPHA_MIN = 1 / 255;
const DIGIT = 1 << 16;

/** Row 2 of (view * model) per model: z_view = r . (x, y, z, 1) (column-major inputs). */
export function depthRows(view: ArrayLike<number>, models: SortModels): Float64Array {
  const n = models.visible.length;
  const rows = new Float64Array(n * 4);
  for (let m = 0; m < n; m++) {
    const b = m * 16;
    for (let col = 0; col < 4; col++) {
      // (V M)[2][col] = sum_k V[2][k] M[k][col]; V[row][k] is view[k * 4 + row]
      let s = 0;
      for (let k = 0; k < 4; k++) s += view[k * 4 + 2] * models.matrices[b + col * 4 + k];
      rows[m * 4 + col] = s;
    }
  }
  return rows;
}

export interface SortResult {
  /** Gaussian indices, back to front */
  order: Uint32Array;
  count: number;
}

const f32 = new Float32Array(1);
const u32 = new Uint32Array(f32.buffer);

/** Cull and sort back to front. `scratch` buffers are reused across calls when large enough. */
export function sortByDepth(input: SortInput, models: SortModels, view: ArrayLike<number>, near: number, keyBits: KeyBits = 32): SortResult {
  const rows = depthRows(view, models);
  const { positions, alphas, kept, count } = input;
  const modelOf = input.models;
  const depth = new Float32Array(count);
  const index = new Uint32Array(count);
  let n = 0;
  let zMin = Infinity;
  let zMax = -Infinity;
  for (let i = 0; i < count; i++) {
    const m = modelOf[i];
    if (!models.visible[m] || alphas[i] <= ALPHA_MIN || (kept && !kept[i])) continue;
    const r = m * 4;
    const z = -(rows[r] * positions[i * 3] + rows[r + 1] * positions[i * 3 + 1] + rows[r + 2] * positions[i * 3 + 2] + rows[r + 3]);
    if (!(z > near)) continue;
    depth[n] = z;
    index[n] = i;
    n++;
    if (z < zMin) zMin = z;
    if (z > zMax) zMax = z;
  }
  const keys = new Uint32Array(n);
  if (keyBits === 32) {
    for (let k = 0; k < n; k++) {
      f32[0] = depth[k];
      keys[k] = ~u32[0] >>> 0; // far (large z) first
    }
  } else {
    const scale = zMax > zMin ? (DIGIT - 1) / (zMax - zMin) : 0;
    for (let k = 0; k < n; k++) keys[k] = DIGIT - 1 - Math.round((depth[k] - zMin) * scale);
  }
  return { order: radixSort(keys, index.subarray(0, n), keyBits), count: n };
}

/** Stable LSD radix sort of `values` by `keys` (16-bit digits); returns the values in key order. */
export function radixSort(keys: Uint32Array, values: Uint32Array, keyBits: KeyBits): Uint32Array {
  const n = keys.length;
  // work on copies: the passes ping-pong between two buffers each
  let k = Uint32Array.from(keys);
  let v = Uint32Array.from(values);
  let kOut = new Uint32Array(n);
  let vOut = new Uint32Array(n);
  const counts = new Uint32Array(DIGIT);
  for (let shift = 0; shift < keyBits; shift += 16) {
    counts.fill(0);
    for (let i = 0; i < n; i++) counts[(k[i] >>> shift) & 0xffff]++;
    let sum = 0;
    for (let d = 0; d < DIGIT; d++) {
      const c = counts[d];
      counts[d] = sum;
      sum += c;
    }
    for (let i = 0; i < n; i++) {
      const at = counts[(k[i] >>> shift) & 0xffff]++;
      kOut[at] = k[i];
      vOut[at] = v[i];
    }
    [k, kOut] = [kOut, k];
    [v, vOut] = [vOut, v];
  }
  return v;
}

/** The slow reference: the same culling, then Array.prototype.sort by depth (far first), ties by index. */
export function sortReference(input: SortInput, models: SortModels, view: ArrayLike<number>, near: number): number[] {
  const out: { i: number; z: number }[] = [];
  for (let i = 0; i < input.count; i++) {
    const m = input.models[i];
    if (!models.visible[m] || input.alphas[i] <= ALPHA_MIN || (input.kept && !input.kept[i])) continue;
    const mat = models.matrices.subarray(m * 16, m * 16 + 16);
    const p = [0, 1, 2].map((r) => mat[r] * input.positions[i * 3] + mat[4 + r] * input.positions[i * 3 + 1] + mat[8 + r] * input.positions[i * 3 + 2] + mat[12 + r]);
    const z = -(view[2] * p[0] + view[6] * p[1] + view[10] * p[2] + view[14]);
    if (Math.fround(z) > near) out.push({ i, z: Math.fround(z) });
  }
  return out.sort((a, b) => b.z - a.z || a.i - b.i).map((x) => x.i);
}
