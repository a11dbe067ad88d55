/** Test helpers shared by the format tests: vector loading and tolerance comparison (SPEC.md "Tolerances"). */
import { readFileSync, readdirSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { join } from 'node:path';
import type { SplatData } from './splats';

export const REPO = fileURLToPath(new URL('../../../', import.meta.url));
export const VECTORS = join(REPO, 'shared-formats', 'vectors');

export type Tolerance = Record<'positions' | 'log_scales' | 'rotations' | 'colors' | 'alphas' | 'sh1' | 'sh_rest', number>;
export interface Values {
  positions: number[];
  scales: number[];
  rotations: number[];
  colors: number[];
  alphas: number[];
  sh: number[];
}
export interface VectorMeta {
  file: string;
  format: 'spz' | 'ply' | 'splat';
  writer: string;
  count: number;
  sh_degree: number;
  antialiased: boolean;
  version?: number;
  fractional_bits?: number;
  tolerance: Tolerance;
  source: Values;
  expected: Values;
}

export function vectorStems(dir = VECTORS): string[] {
  return readdirSync(dir).filter((f) => f.endsWith('.json')).map((f) => f.slice(0, -5)).sort();
}

export function loadVector(stem: string, dir = VECTORS): { meta: VectorMeta; data: Uint8Array } {
  const meta = JSON.parse(readFileSync(join(dir, `${stem}.json`), 'utf8')) as VectorMeta;
  return { meta, data: new Uint8Array(readFileSync(join(dir, meta.file))) };
}

export const EXACT: Tolerance = { positions: 1e-6, log_scales: 1e-6, rotations: 1e-6, colors: 1e-6, alphas: 1e-6, sh1: 1e-6, sh_rest: 1e-6 };

/** Max |got - want| per tolerance field; scales compared as logs, quaternions up to sign. */
export function fieldErrors(got: SplatData, want: Values): Record<string, number> {
  const maxDiff = (a: ArrayLike<number>, b: number[], map = (v: number) => v) => {
    let m = 0;
    for (let i = 0; i < b.length; i++) m = Math.max(m, Math.abs(map(a[i]) - map(b[i])));
    return m;
  };
  let rot = 0;
  for (let i = 0; i < got.count; i++) {
    let plus = 0;
    let minus = 0;
    for (let c = 0; c < 4; c++) {
      plus = Math.max(plus, Math.abs(got.rotations[i * 4 + c] - want.rotations[i * 4 + c]));
      minus = Math.max(minus, Math.abs(got.rotations[i * 4 + c] + want.rotations[i * 4 + c]));
    }
    rot = Math.max(rot, Math.min(plus, minus));
  }
  const errors: Record<string, number> = {
    positions: maxDiff(got.positions, want.positions),
    log_scales: maxDiff(got.scales, want.scales, Math.log),
    rotations: rot,
    colors: maxDiff(got.colors, want.colors),
    alphas: maxDiff(got.alphas, want.alphas),
  };
  const k = want.sh.length / Math.max(got.count * 3, 1);
  if (k > 0) {
    let sh1 = 0;
    let rest = 0;
    for (let i = 0; i < want.sh.length; i++) {
      const e = Math.abs(got.sh[i] - want.sh[i]);
      if (Math.floor(i / 3) % k < 3) sh1 = Math.max(sh1, e);
      else rest = Math.max(rest, e);
    }
    errors.sh1 = sh1;
    errors.sh_rest = rest;
  }
  return errors;
}

export function overTolerance(got: SplatData, want: Values, tol: Tolerance): Record<string, [number, number]> {
  const out: Record<string, [number, number]> = {};
  for (const [key, err] of Object.entries(fieldErrors(got, want))) {
    const t = tol[key as keyof Tolerance];
    if (err > t) out[key] = [err, t];
  }
  return out;
}
