/**
 * The decoded splat layout every reader produces and the renderer consumes
 * (SPEC.md "Decoded splats"; the Python twin is strata/bundle/splats.py).
 */
import { SH_BASIS } from './sh-basis';

export const SH_C0 = SH_BASIS.C0;
export const MAX_SH_DEGREE = 3;

export interface SplatData {
  count: number;
  shDegree: number;
  /** [N*3] metres, RUB */
  positions: Float32Array;
  /** [N*3] metres, linear standard deviations */
  scales: Float32Array;
  /** [N*4] unit quaternions (x, y, z, w) */
  rotations: Float32Array;
  /** [N*3] base colour 0.5 + SH_C0 * f_dc (may leave [0, 1]) */
  colors: Float32Array;
  /** [N] opacity in [0, 1] */
  alphas: Float32Array;
  /** [N * K * 3] higher SH coefficients, coefficient-major, colour inner; K = shRestCount(shDegree) */
  sh: Float32Array;
  antialiased: boolean;
}

/** Non-DC SH coefficients per colour channel: 0, 3, 8, 15 for degrees 0..3. */
export function shRestCount(degree: number): number {
  return (degree + 1) * (degree + 1) - 1;
}

export function allocSplats(count: number, shDegree: number, antialiased = false): SplatData {
  return {
    count,
    shDegree,
    positions: new Float32Array(count * 3),
    scales: new Float32Array(count * 3),
    rotations: new Float32Array(count * 4),
    colors: new Float32Array(count * 3),
    alphas: new Float32Array(count),
    sh: new Float32Array(count * shRestCount(shDegree) * 3),
    antialiased,
  };
}

/** The typed arrays' buffers, for postMessage transfer lists. */
export function splatBuffers(s: SplatData): ArrayBuffer[] {
  return [s.positions, s.scales, s.rotations, s.colors, s.alphas, s.sh].map((a) => a.buffer as ArrayBuffer);
}

// Each real SH basis function (3DGS order) is even or odd in y and z; RDF <-> RUB
// is (x, y, z) -> (x, -y, -z), so coefficients keep or flip sign (SPEC.md "PLY").
const SH_FLIP_YZ = [-1, -1, 1, -1, 1, 1, -1, 1, -1, 1, -1, -1, 1, -1, 1];

/** RDF <-> RUB in place (its own inverse): negate y and z of positions, quaternions and SH. */
export function flipYZ(s: SplatData): SplatData {
  const k = shRestCount(s.shDegree);
  for (let i = 0; i < s.count; i++) {
    s.positions[i * 3 + 1] = -s.positions[i * 3 + 1];
    s.positions[i * 3 + 2] = -s.positions[i * 3 + 2];
    s.rotations[i * 4 + 1] = -s.rotations[i * 4 + 1];
    s.rotations[i * 4 + 2] = -s.rotations[i * 4 + 2];
    for (let j = 0; j < k; j++) {
      if (SH_FLIP_YZ[j] < 0) {
        const o = (i * k + j) * 3;
        s.sh[o] = -s.sh[o];
        s.sh[o + 1] = -s.sh[o + 1];
        s.sh[o + 2] = -s.sh[o + 2];
      }
    }
  }
  return s;
}
