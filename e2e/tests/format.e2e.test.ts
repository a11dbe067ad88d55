/**
 * The format decoders in a real browser: the built page, served by the real
 * server, decodes every golden vector through its Web Worker (DecompressionStream
 * for gzip, fzstd for zstd) and must match the expected values.
 */
import { readFileSync, readdirSync } from 'node:fs';
import { join } from 'node:path';
import type { Page } from 'playwright-core';
import { beforeAll, describe, expect, inject, it } from 'vitest';
import { usePage } from '../src/browser';
import { REPO } from '../src/paths';

const VECTORS = join(REPO, 'shared-formats', 'vectors');
const stems = readdirSync(VECTORS).filter((f) => f.endsWith('.json')).map((f) => f.slice(0, -5)).sort();

const base = inject('baseUrl');
const current = usePage();
let page: Page;

beforeAll(async () => {
  page = current();
  await page.goto(`${base}/`);
});

interface Meta {
  file: string;
  count: number;
  sh_degree: number;
  expected: Record<'positions' | 'scales' | 'rotations' | 'colors' | 'alphas' | 'sh', number[]>;
}

describe('decoding in Chromium', () => {
  it.each(stems)('%s', async (stem) => {
    const meta = JSON.parse(readFileSync(join(VECTORS, `${stem}.json`), 'utf8')) as Meta;
    const errors = await page.evaluate(
      async ({ url, expected }) => {
        const { loader } = (window as unknown as { strata: { loader: { loadUrl(u: string): Promise<{ splats: Record<string, unknown> }> } } }).strata;
        const { splats } = await loader.loadUrl(url);
        const out: Record<string, number> = { count: splats.count as number, shDegree: splats.shDegree as number };
        for (const key of Object.keys(expected) as (keyof typeof expected)[]) {
          const got = splats[key] as Float32Array;
          let worst = 0;
          for (let i = 0; i < expected[key].length; i++) {
            const a = got[i];
            const b = expected[key][i];
            // quaternions may differ by sign as a whole, but vectors are decoded by the same rules: compare directly
            worst = Math.max(worst, key === 'scales' ? Math.abs(Math.log(a) - Math.log(b)) : Math.abs(a - b));
          }
          out[key] = worst;
        }
        return out;
      },
      { url: `/scenes/vectors/${meta.file}`, expected: meta.expected },
    );
    expect(errors.count).toBe(meta.count);
    expect(errors.shDegree).toBe(meta.sh_degree);
    for (const key of ['positions', 'scales', 'rotations', 'colors', 'alphas', 'sh']) expect(errors[key], key).toBeLessThan(1e-6);
  });
});

describe('the inspector page', () => {
  it('opens ?url= in the viewer and shows what the file holds', async () => {
    await page.goto(`${base}/?url=${encodeURIComponent('/scenes/vectors/spz_v3_sh3.spz')}`);
    await page.waitForSelector('#summary:not([hidden])');
    expect(await page.getAttribute('#summary', 'data-count')).toBe('5');
    expect(await page.textContent('#summary-facts')).toContain('SH degree3');
  });

  it('says in words when a file is missing or not a splat file', async () => {
    await page.goto(`${base}/?url=${encodeURIComponent('/scenes/vectors/nope.spz')}`);
    await page.waitForSelector('#viewer-error:not([hidden])');
    expect(await page.textContent('#viewer-error')).toContain('could not be downloaded');
    await page.goto(`${base}/?url=${encodeURIComponent('/scenes/vectors/spz_v3_sh0.json')}`);
    await page.waitForSelector('#viewer-error:not([hidden])');
    const text = await page.textContent('#viewer-error');
    expect(text).toContain('not a splat file');
    expect(text).toContain('file: format');
  });

  it('reports a corrupt SPZ with the field that is wrong', async () => {
    const bytes = readFileSync(join(VECTORS, 'spz_v4_sh0.spz'));
    bytes.writeUInt32LE(9, 4); // version 9
    await page.goto(`${base}/`);
    await page.setInputFiles('#file', { name: 'broken.spz', mimeType: 'application/octet-stream', buffer: bytes });
    await page.waitForSelector('#error:not([hidden])');
    expect(await page.textContent('#error')).toContain('header.version');
  });
});
