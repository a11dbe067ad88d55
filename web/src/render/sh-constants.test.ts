import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { SH_BASIS } from '../format/sh-basis';
import { SH_C0 } from '../format/splats';
import drawWgsl from './draw/splat-draw.wgsl?raw';
import preprocessWgsl from './preprocess/preprocess.wgsl?raw';
import { GLSL_SH_BASIS, WGSL_SH_BASIS } from './sh-constants';
import splatFrag from './webgl2/splat.frag?raw';
import splatVert from './webgl2/splat.vert?raw';

const source = (relative: string) => readFileSync(new URL(relative, import.meta.url), 'utf8');
const numbers = (text: string) => [...text.matchAll(/-?\d+\.\d+(?:e[+-]?\d+)?/g)].map((m) => Number(m[0]));

/** `C0 = number` and `C2 = (n, n, ...)` (over several lines) at the top level of server/strata/ops/sh.py */
function pythonBasis(): Record<string, number[]> {
  const text = source('../../../server/strata/ops/sh.py');
  const out: Record<string, number[]> = {};
  for (const m of text.matchAll(/^(C\d) = (\([^)]*\)|[-0-9.e]+)/gm)) out[m[1]] = numbers(m[2]);
  return out;
}

/** each constant's values as declared in generated shader text (`const C2 = array<f32, 5>(...)`, `const float C2[5] = ...`) */
function declared(text: string): Record<string, number[]> {
  const out: Record<string, number[]> = {};
  for (const line of text.split('\n').filter((l) => l.trim())) {
    const name = /const (?:float )?(C\d)\b/.exec(line)![1];
    out[name] = numbers(line.slice(line.indexOf('=')));
  }
  return out;
}

const web = { C0: [SH_BASIS.C0], C1: [SH_BASIS.C1], C2: [...SH_BASIS.C2], C3: [...SH_BASIS.C3] };

describe('the SH basis constants', () => {
  it('are the Python definition\'s, double for double', () => {
    expect(web).toEqual(pythonBasis());
    expect(SH_C0).toBe(SH_BASIS.C0);
  });

  it('are the real SH normalisations (3DGS basis order and signs)', () => {
    const k = (a: number) => Math.sqrt(a / Math.PI);
    const closed = {
      C0: [k(1) / 2], C1: [k(3 / 4)],
      C2: [k(15) / 2, -k(15) / 2, k(5) / 4, -k(15) / 2, k(15) / 4],
      C3: [-k(35 / 2) / 4, k(105) / 2, -k(21 / 2) / 4, k(7) / 4, -k(21 / 2) / 4, k(105) / 4, -k(35 / 2) / 4],
    };
    for (const [name, values] of Object.entries(closed)) {
      values.forEach((v, i) => expect([name, i, web[name as keyof typeof web][i]]).toEqual([name, i, expect.closeTo(v, 15)]));
    }
  });

  it('reach both shader languages unchanged: the generated WGSL and GLSL declare the Python values', () => {
    const { C0: _dc, ...bands } = pythonBasis(); // the DC term is folded into the colour on the CPU
    expect(declared(WGSL_SH_BASIS)).toEqual(bands);
    expect(declared(GLSL_SH_BASIS)).toEqual(bands);
  });

  it('are typed in no shader: each takes the generated declarations', () => {
    const shaders: Record<string, string> = { 'preprocess.wgsl': preprocessWgsl, 'splat-draw.wgsl': drawWgsl, 'splat.vert': splatVert, 'splat.frag': splatFrag };
    const digits = Object.values(web).flat().map((v) => Math.abs(v).toFixed(6));
    for (const [name, text] of Object.entries(shaders)) {
      for (const d of digits) expect([name, d, text.includes(d)]).toEqual([name, d, false]);
      expect([name, /const\s+(float\s+)?C\d\b/.test(text)]).toEqual([name, false]);
    }
    expect(source('./preprocess/preprocess.ts')).toMatch(/\$\{WGSL_SH_BASIS\}/);
    expect(source('./webgl2/gl-program.ts')).toMatch(/withDefines\(splatVert, [^)]*GLSL_SH_BASIS/);
  });
});
