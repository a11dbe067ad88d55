/**
 * The WebGL2 path's depth sort, pure (the sort worker runs it; vitest checks it against sortReference).
 * Per Gaussian: its camera-space centre c = (view * model) (x, y, z, 1), culled when z = -c.z <= near, its model is
 * hidden, its opacity is at most 1/255, the splat budget dropped it, or (given frusta: the view, both eyes)
 * the vertex shader's own screen test (EWA 3-sigma box vs the image, CULL_MARGIN_PX wider) fails in every
 * one, which spares the shader those instances; the rest are ordered back to front by their distance from
 * the camera |c| (not z: the server's rasterisers' order, server/strata/ops/rasterize_reference.py SORT, the same in
 * every direction from one point, which the capture point's colours are solved for; far first) by an LSD
 * radix sort over 16-bit digits: 32-bit keys (the float bits of |c|, flipped: positive floats order as their
 * bits) take two counting passes, 16-bit keys (|c| quantised over this frame's range) one. Both are stable,
 * so equal keys keep index order, as the reference does.
 */
import { mat3, quat, type ReadonlyQuat } from 'gl-matrix';
import { REFERENCE } from '../raster-constants';

export type KeyBits = 16 | 32;

/** A view the Gaussians must be seen in to be kept (any one of several: both eyes in XR). */
export interface CullFrustum {
  /** world -> camera, column-major */
  view: ArrayLike<number>;
  fx: number;
  fy: number;
  cx: number;
  cy: number;
  width: number;
  height: number;
}

/**
 * Pixels added around the image by the worker's cull: it runs the shader's screen test (EWA 3-sigma
 * box against the image) in float64, so a Gaussian on the image's edge by a float32 hair is kept and
 * left to the vertex shader, which culls exactly.
 */
export const CULL_MARGIN_PX = 2;
const { LOW_PASS, FRUSTUM_CLAMP } = REFERENCE;

export interface SortInput {
  /** [N*3] model-space positions */
  positions: Float32Array;
  /** [N] model index per Gaussian */
  models: Uint32Array;
  /** [N] opacity */
  alphas: Float32Array;
  /** [N] 1 = kept by the splat budget (null: all kept) */
  kept: Uint8Array | null;
  /** [N*6] model-space 3D covariances (xx, xy, xz, yy, yz, zz; covariance6()), needed when culling to frusta */
  covariances?: Float32Array;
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

/** Rows 0-2 of (view * model) per model, 12 numbers each: camera-space c_row = r_row . (x, y, z, 1) (column-major inputs). */
export function viewRows(view: ArrayLike<number>, models: SortModels): Float64Array {
  const n = models.visible.length;
  const rows = new Float64Array(n * 12);
  for (let m = 0; m < n; m++) {
    const b = m * 16;
    for (let row = 0; row < 3; row++) {
      for (let col = 0; col < 4; col++) {
        // (V M)[row][col] = sum_k V[row][k] M[k][col]; V[row][k] is view[k * 4 + row]
        let s = 0;
        for (let k = 0; k < 4; k++) s += view[k * 4 + row] * models.matrices[b + col * 4 + k];
        rows[m * 12 + row * 4 + col] = s;
      }
    }
  }
  return rows;
}

export interface SortResult {
  /** Gaussian indices, back to front */
  order: Uint32Array;
  count: number;
}

const R = new Float64Array(9); // covariance6's scratch: one Gaussian at a time
const Q = new Float64Array(4);

/** Sigma = R S S R^T of a Gaussian (quaternion xyzw, normalised here; zero: no turn) as its 6 unique entries. */
export function covariance6(scale: ArrayLike<number>, q: ReadonlyQuat, out: Float32Array, at: number): void {
  const r = mat3.fromQuat(R, quat.normalize(Q, q)); // column-major: R[k * 3 + i] is row i of column k
  const [s0, s1, s2] = [scale[0] * scale[0], scale[1] * scale[1], scale[2] * scale[2]];
  const e = (i: number, j: number) => r[i] * r[j] * s0 + r[3 + i] * r[3 + j] * s1 + r[6 + i] * r[6 + j] * s2;
  out[at] = e(0, 0);
  out[at + 1] = e(0, 1);
  out[at + 2] = e(0, 2);
  out[at + 3] = e(1, 1);
  out[at + 4] = e(1, 2);
  out[at + 5] = e(2, 2);
}

interface FrustumTest {
  f: CullFrustum;
  /** rows 0..2 of (view * model) per model, 12 per model (its 3x3 part is W A, camera <- model linear) */
  rows: Float64Array;
}

function frustumTest(f: CullFrustum, models: SortModels): FrustumTest {
  return { f, rows: viewRows(f.view, models) };
}

/** The vertex shader's screen test for Gaussian i of model m (EWA box against the image widened by CULL_MARGIN_PX). */
function onScreen(ft: FrustumTest, m: number, p: Float32Array, cov: Float32Array, i: number, near: number): boolean {
  const o = m * 12;
  const R = ft.rows;
  const px = p[i * 3];
  const py = p[i * 3 + 1];
  const pz = p[i * 3 + 2];
  const x = R[o] * px + R[o + 1] * py + R[o + 2] * pz + R[o + 3];
  const y = R[o + 4] * px + R[o + 5] * py + R[o + 6] * pz + R[o + 7];
  const z = -(R[o + 8] * px + R[o + 9] * py + R[o + 10] * pz + R[o + 11]);
  if (!(z > near)) return false;
  const { fx, fy, cx, cy, width, height } = ft.f;
  const tx = Math.min(Math.max(x / z, (-FRUSTUM_CLAMP * cx) / fx), (FRUSTUM_CLAMP * (width - cx)) / fx) * z;
  const ty = Math.min(Math.max(y / z, (-FRUSTUM_CLAMP * (height - cy)) / fy), (FRUSTUM_CLAMP * cy) / fy) * z;
  // J = [[fx/z, 0, fx tx/z^2], [0, -fy/z, -fy ty/z^2]] acting on camera coordinates; u = (W A)^T j puts it in model space
  const j0 = [fx / z, 0, (fx * tx) / (z * z)];
  const j1 = [0, -fy / z, (-fy * ty) / (z * z)];
  const u0 = [0, 1, 2].map((c) => R[o + c] * j0[0] + R[o + 4 + c] * j0[1] + R[o + 8 + c] * j0[2]);
  const u1 = [0, 1, 2].map((c) => R[o + c] * j1[0] + R[o + 4 + c] * j1[1] + R[o + 8 + c] * j1[2]);
  const b = i * 6;
  const [sxx, sxy, sxz, syy, syz, szz] = [cov[b], cov[b + 1], cov[b + 2], cov[b + 3], cov[b + 4], cov[b + 5]];
  const form = (a: number[], c: number[]) =>
    a[0] * (sxx * c[0] + sxy * c[1] + sxz * c[2]) + a[1] * (sxy * c[0] + syy * c[1] + syz * c[2]) + a[2] * (sxz * c[0] + syz * c[1] + szz * c[2]);
  const cxx = form(u0, u0) + LOW_PASS;
  const cxy = form(u0, u1);
  const cyy = form(u1, u1) + LOW_PASS;
  if (!(cxx * cyy - cxy * cxy > 1e-12)) return false;
  const lambda = 0.5 * (cxx + cyy) + Math.sqrt(Math.max(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy, 0));
  const radius = Math.ceil(3 * Math.sqrt(lambda)) + CULL_MARGIN_PX;
  const mx = cx + (fx * x) / z;
  const my = cy - (fy * y) / z;
  return mx + radius > 0 && mx - radius < width && my + radius > 0 && my - radius < height;
}

/** The frusta cull: a Gaussian is kept when the shader's screen test passes in any frustum. */
function makeCull(input: SortInput, models: SortModels, frusta: CullFrustum[] | undefined, near: number): ((i: number, m: number) => boolean) | null {
  if (!frusta || frusta.length === 0) return null;
  const cov = input.covariances;
  if (!cov) throw new Error('culling to frusta needs the covariances');
  const tests = frusta.map((f) => frustumTest(f, models));
  const p = input.positions;
  return (i, m) => {
    for (const ft of tests) if (onScreen(ft, m, p, cov, i, near)) return true;
    return false;
  };
}

const f32 = new Float32Array(1);
const u32 = new Uint32Array(f32.buffer);

/** Cull and sort back to front. `scratch` buffers are reused across calls when large enough. */
export function sortByDepth(input: SortInput, models: SortModels, view: ArrayLike<number>, near: number, keyBits: KeyBits = 32, frusta?: CullFrustum[]): SortResult {
  const rows = viewRows(view, models);
  const inView = makeCull(input, models, frusta, near);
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
    const r = m * 12;
    const x = positions[i * 3];
    const y = positions[i * 3 + 1];
    const w = positions[i * 3 + 2];
    const cz = rows[r + 8] * x + rows[r + 9] * y + rows[r + 10] * w + rows[r + 11];
    if (!(-cz > near)) continue;
    if (inView && !inView(i, m)) continue;
    const cx = rows[r] * x + rows[r + 1] * y + rows[r + 2] * w + rows[r + 3];
    const cy = rows[r + 4] * x + rows[r + 5] * y + rows[r + 6] * w + rows[r + 7];
    const z = Math.sqrt(cx * cx + cy * cy + cz * cz); // the sort key: distance from the camera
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
export function sortReference(input: SortInput, models: SortModels, view: ArrayLike<number>, near: number, frusta?: CullFrustum[]): number[] {
  const inView = makeCull(input, models, frusta, near);
  const out: { i: number; z: number }[] = [];
  for (let i = 0; i < input.count; i++) {
    const m = input.models[i];
    if (!models.visible[m] || input.alphas[i] <= ALPHA_MIN || (input.kept && !input.kept[i])) continue;
    const mat = models.matrices.subarray(m * 16, m * 16 + 16);
    const p = [0, 1, 2].map((r) => mat[r] * input.positions[i * 3] + mat[4 + r] * input.positions[i * 3 + 1] + mat[8 + r] * input.positions[i * 3 + 2] + mat[12 + r]);
    const c = [0, 1, 2].map((r) => view[r] * p[0] + view[4 + r] * p[1] + view[8 + r] * p[2] + view[12 + r]);
    const dist = Math.hypot(c[0], c[1], c[2]); // the key: distance from the camera (view z only culls)
    if (-c[2] > near && (!inView || inView(i, m))) out.push({ i, z: Math.fround(dist) });
  }
  return out.sort((a, b) => b.z - a.z || a.i - b.i).map((x) => x.i);
}
