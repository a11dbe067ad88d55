/**
 * The WebGL2 path in Chromium (SwiftShader GL): the same reference-image comparison as the WebGPU
 * renderer (viewer.e2e.test.ts) against the Python reference rasteriser, the worker sort keeping up with
 * the view, layer visibility, the automatic fallback when WebGPU is missing, and the splat budget.
 */
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import type { Page } from 'playwright-core';
import { beforeAll, describe, expect, inject, it } from 'vitest';
import { launchPage, usePage } from '../src/browser';
import { camFragment, openViewer, pixelDiff, psnr, readCanvas, setPose, setVisible, viewerState, type Pose } from '../src/viewer';

const base = inject('baseUrl');
const dataDir = inject('dataDir');
const WIDTH = 256;
const HEIGHT = 192;
const current = usePage({ viewport: { width: WIDTH, height: HEIGHT }, deviceScaleFactor: 1 });
let page: Page;
let meta: { width: number; height: number; pose: Pose; splats: number; layers: Record<string, number> };
let reference: Float32Array;

beforeAll(() => {
  page = current();
  meta = JSON.parse(readFileSync(join(dataDir, 'viewer-ref.reference.json'), 'utf8'));
  const raw = readFileSync(join(dataDir, 'viewer-ref.reference.f32'));
  reference = new Float32Array(raw.buffer.slice(raw.byteOffset, raw.byteOffset + raw.byteLength));
});

const url = (search: string, pose: Pose) => `${base}/scenes/viewer-ref?${search}#${camFragment(pose)}&ui=0`;

describe('WebGL2 renderer against the Python reference rasteriser', () => {
  it('renders the reference bundle at the reference pose within 45 dB PSNR (its depth order too), and a 2 degree error loses the match', async () => {
    const state = await openViewer(page, url('renderer=webgl2', meta.pose));
    expect(state.status).toBe('ready');
    expect(await page.getAttribute('.viewer', 'data-renderer')).toBe('webgl2');
    expect(state.splatsLoaded).toBe(meta.splats);
    const pixels = await readCanvas(page);
    expect([pixels.width, pixels.height]).toEqual([meta.width, meta.height]);
    expect(pixels.splatsDrawn).toBeGreaterThan(meta.splats * 0.5);
    const db = psnr(pixels, reference);
    console.log(`WebGL2 vs reference rasteriser: PSNR ${db.toFixed(2)} dB (${pixels.splatsDrawn} of ${meta.splats} Gaussians kept by the worker cull, ${WIDTH}x${HEIGHT})`);
    // 59.7 dB here; the same picture drawn in view-z order instead of by distance from the camera (the server's
    // rasterisers' order, rasterize_reference.SORT) scores 36.5 dB, so 30 would not see a wrong order
    expect(db).toBeGreaterThanOrEqual(45);
    await setPose(page, { ...meta.pose, yaw: meta.pose.yaw + 2 });
    expect(psnr(await readCanvas(page), reference)).toBeLessThan(25);
    // back at the reference pose the worker's order follows the view again
    await setPose(page, meta.pose);
    expect(psnr(await readCanvas(page), reference)).toBeCloseTo(db, 1);
  });

  it('draws the same picture as the WebGPU renderer, also where much of the scene is off screen', async () => {
    const turned: Pose = { ...meta.pose, yaw: meta.pose.yaw + 28, pitch: meta.pose.pitch + 10 };
    const render = async (path: string) => {
      await openViewer(page, url(`renderer=${path}`, meta.pose));
      expect(await page.getAttribute('.viewer', 'data-renderer')).toBe(path); // the renderer that ran, not a fallback
      const at = await readCanvas(page);
      await setPose(page, turned);
      return [at, await readCanvas(page)];
    };
    const gpu = await render('webgpu');
    const gl = await render('webgl2');
    for (const k of [0, 1]) {
      const diff = pixelDiff(gpu[k], gl[k]);
      const big = diff.filter((d) => d > 8).length;
      const mean = diff.reduce((s, d) => s + d, 0) / diff.length;
      console.log(`WebGL2 vs WebGPU (${k ? 'turned' : 'reference pose'}): mean ${mean.toFixed(3)} levels, ${big} of ${diff.length} pixels differ by more than 8 levels; instances ${gl[k].splatsDrawn} (worker cull) vs ${gpu[k].splatsDrawn} (WebGPU preprocess)`);
      expect(mean).toBeLessThan(1);
      expect(big).toBeLessThan(diff.length * 0.005);
      // the worker's cull keeps what the shader draws, with a 2 px margin: never fewer than WebGPU's exact count
      expect(gl[k].splatsDrawn).toBeGreaterThanOrEqual(gpu[k].splatsDrawn);
      expect(gl[k].splatsDrawn).toBeLessThanOrEqual(gpu[k].splatsDrawn * 1.05 + 5);
    }
    expect(gpu[1].splatsDrawn).toBeLessThan(meta.splats * 0.8); // the turned view really leaves Gaussians out
  });

  it('hiding a layer drops exactly its Gaussians from the sorted order and restores the image when shown', async () => {
    await openViewer(page, url('renderer=webgl2', meta.pose));
    const all = await readCanvas(page);
    const hidden = await setVisible(page, 'layer-1', false);
    expect(all.splatsDrawn - hidden.splatsDrawn).toBeGreaterThan(meta.layers['layer-1'] * 0.9);
    expect(pixelDiff(await readCanvas(page), all).filter((d) => d > 1).length).toBeGreaterThan(100);
    await setVisible(page, 'layer-1', true);
    const restored = await readCanvas(page);
    expect(restored.splatsDrawn).toBe(all.splatsDrawn);
    expect(pixelDiff(restored, all).filter((d) => d > 1).length).toBe(0);
  });

  it('the splat budget keeps the largest, most opaque Gaussians: fewer drawn, most of the picture kept', async () => {
    const budget = Math.round(meta.splats / 2);
    await openViewer(page, url(`renderer=webgl2&budget=${budget}`, meta.pose));
    const pixels = await readCanvas(page);
    const stats = await page.evaluate(() => (document.querySelector('#stats') as HTMLElement).textContent);
    expect(pixels.splatsDrawn).toBeLessThanOrEqual(budget);
    const db = psnr(pixels, reference);
    console.log(`WebGL2 with a budget of ${budget} of ${meta.splats}: ${pixels.splatsDrawn} drawn, PSNR ${db.toFixed(2)} dB (${stats})`);
    expect(db).toBeGreaterThan(18);
    expect(db).toBeLessThan(psnr(await (async () => {
      await openViewer(page, url('renderer=webgl2', meta.pose));
      return readCanvas(page);
    })(), reference));
  });
});

describe('choosing the renderer', () => {
  it('uses WebGPU when it has an adapter, and says so', async () => {
    await openViewer(page, `${base}/scenes/viewer-ref#${camFragment(meta.pose)}`);
    expect((await viewerState(page) as unknown as { renderer: string }).renderer).toBe('webgpu');
    expect(await page.textContent('#renderer-path')).toBe('Drawn with WebGPU');
    await page.waitForFunction(() => /^WebGPU ·/.test(document.querySelector('#stats')?.textContent ?? ''));
  });

  it('falls back to WebGL2 without WebGPU, says why, and renders the reference within 30 dB', async () => {
    const plain = await launchPage({ viewport: { width: WIDTH, height: HEIGHT }, deviceScaleFactor: 1 });
    try {
      await plain.page.addInitScript(() => {
        delete (Navigator.prototype as { gpu?: unknown }).gpu;
      });
      const state = await openViewer(plain.page, `${base}/scenes/viewer-ref#${camFragment(meta.pose)}`);
      expect(state.status).toBe('ready');
      expect(await plain.page.getAttribute('.viewer', 'data-renderer')).toBe('webgl2');
      expect(await plain.page.textContent('#renderer-path')).toMatch(/^Drawn with WebGL2 \(This browser does not offer WebGPU/);
      await plain.page.evaluate(() => (document.querySelector('.overlay') as HTMLElement).hidden = true);
      expect(psnr(await readCanvas(plain.page), reference)).toBeGreaterThanOrEqual(30);
      // forcing WebGPU there is an error in words
      await plain.page.goto(`${base}/scenes/viewer-ref?renderer=webgpu`);
      await plain.page.waitForSelector('#viewer-error:not([hidden])');
      expect(await plain.page.textContent('#viewer-error')).toContain('WebGPU is not available');
    } finally {
      await plain.close();
    }
  });

  it('a bad ?renderer= or ?budget= is an error naming the parameter', async () => {
    await page.goto(`${base}/scenes/viewer-ref?renderer=vulkan`);
    await page.waitForSelector('#viewer-error:not([hidden])');
    expect(await page.textContent('#viewer-error')).toContain('renderer=vulkan is not a renderer');
    await page.goto(`${base}/scenes/viewer-ref?renderer=webgl2&budget=lots`);
    await page.waitForSelector('#viewer-error:not([hidden])');
    expect(await page.textContent('#viewer-error')).toContain('budget=lots is not a splat count');
  });
});
