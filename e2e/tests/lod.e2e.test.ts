/**
 * Levels of detail in Chromium (fixtures/lod_scene.py: three layers, ~20k Gaussians, levels from 1,000),
 * on both renderers and in VR under iwer: the scene shows from its coarsest levels within a small share of
 * its bytes, a small ?budget= keeps coarse levels and stays within it, a large one streams to the finest
 * levels, and the change of level blends over several frames instead of jumping in one.
 */
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import type { Page } from 'playwright-core';
import { afterAll, beforeAll, describe, expect, inject, it } from 'vitest';
import { launchPage } from '../src/browser';
import { openViewer, pixelDiff, readCanvas, type Pixels } from '../src/viewer';
import { installIwer, xrFrames, xrInfo } from '../src/xr';

const base = inject('baseUrl');
const dataDir = inject('dataDir');
let meta: { splats: number; bytes_all: number; levels: Record<string, number[]> };
let browser: { page: Page; close: () => Promise<void> };

type Lod = { state(): { splatsDrawn: number; lodSplats: number; budget: number; levels: Record<string, number>; firstFrameBytes: number | null; bytesLoaded: number }; setBudget(n: number): Promise<void>; lodSettled(): Promise<void> };
const lodState = (page: Page) => page.evaluate(() => (window as unknown as { strata: { viewer: Lod } }).strata.viewer.state());
const meanDiff = (a: Pixels, b: Pixels) => pixelDiff(a, b).reduce((s, v) => s + v, 0) / (a.width * a.height);

beforeAll(async () => {
  meta = JSON.parse(readFileSync(join(dataDir, 'viewer-lod.lod.json'), 'utf8'));
  browser = await launchPage({ viewport: { width: 192, height: 128 }, deviceScaleFactor: 1 });
});
afterAll(async () => browser?.close());

describe.each(['webgpu', 'webgl2'])('levels of detail on %s', (renderer) => {
  it('shows the coarse levels first, keeps a small budget, and blends to the finest under a large one', async () => {
    const page = browser.page;
    const coarseBudget = 4_000;
    const state = await openViewer(page, `${base}/scenes/viewer-lod?renderer=${renderer}&budget=${coarseBudget}#ui=0`);
    expect(state.status).toBe('ready');
    let s = await lodState(page);
    expect(s.budget).toBe(coarseBudget);
    expect(s.lodSplats).toBeLessThanOrEqual(coarseBudget);
    expect(Object.values(s.levels).every((k) => k >= 1)).toBe(true);
    expect(s.firstFrameBytes).not.toBeNull();
    expect(s.firstFrameBytes! / meta.bytes_all).toBeLessThan(0.1);
    expect(s.bytesLoaded).toBeLessThan(meta.bytes_all * 0.5); // the finest levels were never fetched
    const coarse = await readCanvas(page);
    expect(coarse.splatsDrawn).toBeLessThanOrEqual(coarseBudget);

    // a large budget: stream and blend, reading frames as it goes
    await page.evaluate(() => {
      const w = window as unknown as { strata: { viewer: Lod }; lodDone: boolean };
      w.lodDone = false;
      void w.strata.viewer.setBudget(1e9).then(() => (w.lodDone = true));
    });
    const frames: Pixels[] = [];
    for (let i = 0; i < 60 && !(await page.evaluate(() => (window as unknown as { lodDone: boolean }).lodDone)); i++) frames.push(await readCanvas(page));
    const fine = await readCanvas(page);
    s = await lodState(page);
    expect(Object.values(s.levels).every((k) => k === 0)).toBe(true);
    expect(fine.splatsDrawn).toBeGreaterThan(coarse.splatsDrawn * 3); // the finest levels hold ~10x the Gaussians
    const total = meanDiff(coarse, fine);
    expect(total).toBeGreaterThan(0.5); // the levels differ visibly
    // no pop: frames drawn meanwhile are mixtures, well away from both ends (a switch would show only the two)
    const between = frames.filter((f) => meanDiff(f, coarse) > 0.15 * total && meanDiff(f, fine) > 0.15 * total);
    console.log(`${renderer}: ${coarse.splatsDrawn} -> ${fine.splatsDrawn} Gaussians drawn, mean difference ${total.toFixed(2)} levels; ${between.length} of ${frames.length} frames read meanwhile were blends; first frame after ${s.firstFrameBytes} of ${meta.bytes_all} bytes`);
    expect(between.length).toBeGreaterThanOrEqual(1);
  }, 120_000);
});

describe('levels of detail in VR (iwer, Meta Quest 3)', () => {
  it('takes the headset budget and follows the head', async () => {
    const vr = await launchPage({ viewport: { width: 192, height: 128 }, deviceScaleFactor: 1 });
    try {
      await installIwer(vr.page);
      await openViewer(vr.page, `${base}/scenes/viewer-lod`);
      const s = await lodState(vr.page);
      expect(s.budget).toBe(1_000_000); // a headset browser's default
      expect(Object.values(s.levels).every((k) => k === 0)).toBe(true);
      await vr.page.waitForSelector('#enter-vr:not([hidden])');
      await vr.page.evaluate(() => (document.querySelector('#enter-vr') as HTMLButtonElement).click()); // under the stats line at this size
      await xrFrames(vr.page, 2);
      // a budget that fits only coarse levels: chosen from the head's view, applied in XR frames
      await vr.page.evaluate(() => (window as unknown as { strata: { viewer: Lod } }).strata.viewer.setBudget(4_000));
      const info = await xrFrames(vr.page, 2);
      const after = await lodState(vr.page);
      expect(Object.values(after.levels).every((k) => k >= 1)).toBe(true);
      expect(info.splatsDrawn).toBeLessThanOrEqual(4_000);
      expect((await xrInfo(vr.page))!.views).toBe(2);
    } finally {
      await vr.close();
    }
  }, 240_000);
});
