import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import drawWgsl from './draw/splat-draw.wgsl?raw';
import preprocessWgsl from './preprocess/preprocess.wgsl?raw';
import { REFERENCE } from './raster-constants';
import splatFrag from './webgl2/splat.frag?raw';
import splatVert from './webgl2/splat.vert?raw';

const source = (relative: string) => readFileSync(new URL(relative, import.meta.url), 'utf8');

/** `NAME = number` or `NAME = a / b` at the top level of a Python module */
function pythonConstants(text: string): Record<string, number> {
  const out: Record<string, number> = {};
  for (const m of text.matchAll(/^([A-Z_]+) = ([0-9.e+-]+)(?: \/ ([0-9.e+-]+))?\s*(?:#.*)?$/gm)) out[m[1]] = Number(m[2]) / (m[3] ? Number(m[3]) : 1);
  return out;
}

const withoutComments = (text: string) => text.replace(/\/\*[\s\S]*?\*\//g, '').replace(/\/\/.*$/gm, '');

describe('the rasteriser constants', () => {
  it('are the Python reference rasteriser\'s', () => {
    const python = pythonConstants(source('../../../server/strata/ops/rasterize_reference.py'));
    for (const [name, value] of Object.entries(REFERENCE)) expect([name, python[name]]).toEqual([name, value]);
  });

  it('are typed nowhere else as literals: not in the shaders, not in the CPU rasterisers', () => {
    const files: Record<string, string> = {
      'preprocess.wgsl': preprocessWgsl, 'splat-draw.wgsl': drawWgsl, 'splat.vert': splatVert, 'splat.frag': splatFrag,
      'ewa-reference.ts': source('./ewa-reference.ts'), 'depth-sort.ts': source('./webgl2/depth-sort.ts'),
    };
    for (const [name, text] of Object.entries(files)) {
      const code = withoutComments(text);
      for (const literal of ['1.3', String(REFERENCE.LOW_PASS), '0.99', '4096.0']) {
        const at = code.search(new RegExp(`(?<![\\w.])${literal.replace('.', '\\.')}(?![\\w.])`));
        expect([name, literal, at]).toEqual([name, literal, -1]);
      }
    }
  });
});
