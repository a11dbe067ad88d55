import { describe, expect, it } from 'vitest';
import source from './radix-sort.wgsl?raw';
import { PASSES, RADIX, RADIX_BITS, ROUNDS, TILE } from './radix-sort';
import { depthKey, radixSortReference } from './radix-sort-reference';

function lcg(seed: number): () => number {
  let s = seed >>> 0;
  return () => (s = (Math.imul(s, 1664525) + 1013904223) >>> 0);
}

describe('radix sort reference', () => {
  it.each([0, 1, 2, 255, 257, 1000, 4097, 65537])('sorts %i keys like a stable comparison sort', (n) => {
    const rand = lcg(n + 7);
    // few distinct high bytes and many duplicates exercise stability in every pass
    const keys = Uint32Array.from({ length: n }, (_, i) => (i % 3 === 0 ? rand() : rand() & 0x0f0000ff));
    const values = Uint32Array.from({ length: n }, (_, i) => i);
    const got = radixSortReference(keys, values);
    const expected = [...values].sort((a, b) => keys[a] - keys[b] || a - b);
    expect(Array.from(got.values)).toEqual(expected);
    expect(Array.from(got.keys)).toEqual(expected.map((i) => keys[i]));
  });

  it('depth keys put far Gaussians first', () => {
    const z = [0.06, 3, 2.5, 100, 1e-3, 7e4, 3];
    const keys = Uint32Array.from(z.map(depthKey));
    const { values } = radixSortReference(keys, Uint32Array.from(z.keys()));
    expect(Array.from(values).map((i) => z[i])).toEqual([7e4, 100, 3, 3, 2.5, 0.06, 1e-3]);
  });
});

describe('radix sort constants', () => {
  it('one source: the shader takes its radix and tile size as overrides, not literals', () => {
    expect(source).toMatch(/override RADIX_BITS: u32;/);
    expect(source).toMatch(/override ROUNDS: u32;/);
    expect(source).not.toMatch(/\b256u?\b/);
    expect(RADIX).toBe(1 << RADIX_BITS);
    expect(PASSES * RADIX_BITS).toBe(32);
    expect(TILE).toBe(ROUNDS * RADIX);
    expect(PASSES % 2).toBe(0);
  });
});
