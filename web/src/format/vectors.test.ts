import { execFileSync } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { afterAll, describe, expect, it } from 'vitest';
import { decodeSplatFile } from './decode';
import { decodeSpz } from './spz';
import { EXACT, REPO, loadVector, overTolerance, vectorStems } from './test-support';

describe('golden vectors', () => {
  const stems = vectorStems();

  it('has the required set', () => {
    expect(stems.length).toBeGreaterThanOrEqual(7);
  });

  it.each(stems)('%s decodes to the expected values and within the quantisation of its source', async (stem) => {
    const { meta, data } = loadVector(stem);
    const splats = await decodeSplatFile(data, meta.file);
    expect(splats.count).toBe(meta.count);
    expect(splats.shDegree).toBe(meta.sh_degree);
    expect(splats.antialiased).toBe(meta.antialiased);
    if (meta.format === 'spz') {
      const { info } = await decodeSpz(data);
      expect([info.version, info.fractionalBits]).toEqual([meta.version, meta.fractional_bits]);
    }
    expect(overTolerance(splats, meta.expected, EXACT)).toEqual({});
    expect(overTolerance(splats, meta.source, meta.tolerance)).toEqual({});
  });
});

describe('random files written by the Python writer', () => {
  const dir = mkdtempSync(join(tmpdir(), 'strata-random-'));
  const python = process.env.STRATA_PYTHON ?? join(REPO, '.venv', 'bin', 'python');
  afterAll(() => rmSync(dir, { recursive: true, force: true }));

  it.each([11, 12])('seed %i: every version, degree and format decodes like the Python reader', async (seed) => {
    const out = join(dir, String(seed));
    execFileSync(python, [join(REPO, 'shared-formats', 'make_vectors.py'), '--random', out, String(seed), '1500'], { stdio: 'pipe' });
    const stems = vectorStems(out);
    expect(stems.length).toBe(17);
    for (const stem of stems) {
      const { meta, data } = loadVector(stem, out);
      const splats = await decodeSplatFile(data, meta.file);
      expect(splats.count, stem).toBe(1500);
      expect(overTolerance(splats, meta.expected, EXACT), stem).toEqual({});
      expect(overTolerance(splats, meta.source, meta.tolerance), stem).toEqual({});
    }
  });
});
