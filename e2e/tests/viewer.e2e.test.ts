/**
 * The 3D viewer in Chromium with software WebGPU: the renderer against the Python reference rasteriser
 * (PSNR), layer toggles, input, ?url= files, the error panel, and the GPU sort against its CPU reference.
 */
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import type { Page } from 'playwright-core';
import { beforeAll, describe, expect, inject, it } from 'vitest';
import { launchPage, usePage } from '../src/browser';
import { REPO } from '../src/paths';
import { camFragment, openViewer, pixelDiff, psnr, readCanvas, setPose, setVisible, viewerState, type Pose } from '../src/viewer';

const base = inject('baseUrl');
const dataDir = inject('dataDir');
const WIDTH = 256;
const HEIGHT = 192;
const current = usePage({ viewport: { width: WIDTH, height: HEIGHT }, deviceScaleFactor: 1 });

/** Hold `keys` frame by frame until `reached(pose)` holds (or `ms` pass), then release them: the
 * controls move by each drawn frame's time, and software rendering under load draws a frame a second
 * or less, so a fixed hold time may see no frame at all. */
const holdKeysUntil = async (page: Page, keys: string[], reached: (pose: Pose) => boolean, ms = 20000): Promise<Pose> => {
  for (const k of keys) await page.keyboard.down(k);
  const deadline = Date.now() + ms;
  try {
    for (;;) {
      await page.evaluate(() => (window as unknown as { strata: { viewer: { frame(): Promise<unknown> } } }).strata.viewer.frame());
      const pose = (await viewerState(page)).pose as Pose;
      if (reached(pose) || Date.now() > deadline) return pose;
    }
  } finally {
    for (const k of keys) await page.keyboard.up(k);
  }
};
const holdKeyUntil = (page: Page, key: string, reached: (pose: Pose) => boolean) => holdKeysUntil(page, [key], reached);
// the pose once the keys are up: the page's own frames can still move it between the last read and the release
const poseAfterRelease = async (page: Page): Promise<Pose> => {
  await page.evaluate(() => (window as unknown as { strata: { viewer: { frame(): Promise<unknown> } } }).strata.viewer.frame());
  return (await viewerState(page)).pose as Pose;
};
let page: Page;

interface ReferenceMeta {
  width: number;
  height: number;
  pose: Pose;
  splats: number;
  layers: Record<string, number>;
}
let meta: ReferenceMeta;
let reference: Float32Array;

beforeAll(() => {
  page = current();
  meta = JSON.parse(readFileSync(join(dataDir, 'viewer-ref.reference.json'), 'utf8'));
  const raw = readFileSync(join(dataDir, 'viewer-ref.reference.f32'));
  reference = new Float32Array(raw.buffer.slice(raw.byteOffset, raw.byteOffset + raw.byteLength));
});

describe('rendering against the Python reference rasteriser', () => {
  it('renders the reference bundle at the reference pose within 45 dB PSNR (its depth order too)', async () => {
    // pinned: the WebGPU renderer against the reference (without ?renderer= a page without WebGPU would fall back to WebGL2)
    const state = await openViewer(page, `${base}/scenes/viewer-ref?renderer=webgpu#${camFragment(meta.pose)}&ui=0`);
    expect(state.status).toBe('ready');
    expect(await page.getAttribute('.viewer', 'data-renderer')).toBe('webgpu'); // the renderer that ran
    expect(state.splatsLoaded).toBe(meta.splats);
    const pixels = await readCanvas(page);
    expect([pixels.width, pixels.height]).toEqual([meta.width, meta.height]);
    expect(pixels.splatsDrawn).toBeGreaterThan(meta.splats * 0.5);
    const db = psnr(pixels, reference);
    console.log(`viewer vs reference rasteriser: PSNR ${db.toFixed(2)} dB (${pixels.splatsDrawn} of ${meta.splats} Gaussians drawn, ${WIDTH}x${HEIGHT})`);
    // 59.7 dB here; the same picture drawn in view-z order instead of by distance from the camera (the server's
    // rasterisers' order, rasterize_reference.SORT) scores 36.5 dB, so 30 would not see a wrong order
    expect(db).toBeGreaterThanOrEqual(45);
    // the same test fails for a wrong view: a 2 degree yaw error must lose the match
    await setPose(page, { ...meta.pose, yaw: meta.pose.yaw + 2 });
    expect(psnr(await readCanvas(page), reference)).toBeLessThan(25);
  });

  it('projects every Gaussian as the reference does: same culling, means, 2D covariances, SH colours, pixel boxes', async () => {
    const ref = JSON.parse(readFileSync(join(dataDir, 'viewer-ref.projection.json'), 'utf8')) as {
      index: number[]; mean: number[][]; cov: number[][]; rgb: number[][]; extent: number[][];
    };
    await openViewer(page, `${base}/scenes/viewer-ref?renderer=webgpu#${camFragment(meta.pose)}&ui=0`);
    expect(await page.getAttribute('.viewer', 'data-renderer')).toBe('webgpu');
    type Item = { index: number; mean: number[]; conic: number[]; extent: number[]; color: number[] };
    const got = await page.evaluate(() => (window as unknown as { strata: { viewer: { projected(): Promise<Item[]> } } }).strata.viewer.projected());
    expect(got.map((g) => g.index)).toEqual(ref.index);
    let worstMean = 0;
    let worstCov = 0;
    let worstColor = 0;
    let boxMismatches = 0;
    got.forEach((g, k) => {
      const [a, b, c] = g.conic; // inverse of the 2D covariance
      const det = a * c - b * b;
      const cov = [c / det, -b / det, a / det];
      worstMean = Math.max(worstMean, ...g.mean.map((m, i) => Math.abs(m - ref.mean[k][i])));
      worstCov = Math.max(worstCov, ...cov.map((v, i) => Math.abs(v - ref.cov[k][i]) / (Math.abs(ref.cov[k][0]) + Math.abs(ref.cov[k][2]))));
      worstColor = Math.max(worstColor, ...g.color.map((v, i) => Math.abs(v - ref.rgb[k][i])));
      if (g.extent[0] !== ref.extent[k][0] || g.extent[1] !== ref.extent[k][1]) boxMismatches++;
    });
    console.log(`GPU projection vs reference over ${got.length} Gaussians: mean ${worstMean.toExponential(2)} px, covariance ${worstCov.toExponential(2)} (relative), colour ${worstColor.toExponential(2)}, ${boxMismatches} pixel boxes differ`);
    expect(worstMean).toBeLessThan(2e-3);
    expect(worstCov).toBeLessThan(1e-3);
    expect(worstColor).toBeLessThan(1e-4);
    expect(boxMismatches).toBeLessThanOrEqual(got.length * 0.002); // a ceil() on the boundary in float32
  });

  it('handles devicePixelRatio: a 128x96 CSS canvas at ratio 2 renders 256x192 device pixels, same image', async () => {
    const hi = await launchPage({ viewport: { width: WIDTH / 2, height: HEIGHT / 2 }, deviceScaleFactor: 2 });
    try {
      await openViewer(hi.page, `${base}/scenes/viewer-ref?renderer=webgpu#${camFragment(meta.pose)}&ui=0`);
      expect(await hi.page.getAttribute('.viewer', 'data-renderer')).toBe('webgpu');
      const pixels = await readCanvas(hi.page);
      expect([pixels.width, pixels.height]).toEqual([WIDTH, HEIGHT]);
      expect(psnr(pixels, reference)).toBeGreaterThanOrEqual(30);
    } finally {
      await hi.close();
    }
  });

  it('follows a resize of the window', async () => {
    await page.setViewportSize({ width: 200, height: 150 });
    await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
    const pixels = await readCanvas(page);
    expect([pixels.width, pixels.height]).toEqual([200, 150]);
    await page.setViewportSize({ width: WIDTH, height: HEIGHT });
  });
});

describe('progressive loading', () => {
  it('draws each file as it arrives, with the progress in bytes and splats', async () => {
    let release = () => {};
    const gate = new Promise<void>((r) => (release = r));
    await page.route('**/viewer-ref/layers/layer-1.spz', async (route) => {
      await gate;
      await route.continue();
    });
    try {
      await page.goto('about:blank');
      await page.goto(`${base}/scenes/viewer-ref#${camFragment(meta.pose)}`);
      const partial = meta.splats - meta.layers['layer-1'];
      await page.waitForFunction((n) => (window as unknown as { strata: { viewer: { state(): { splatsLoaded: number } } | null } }).strata.viewer?.state().splatsLoaded === n, partial);
      expect((await readCanvas(page)).splatsDrawn).toBe(partial);
      const text = await page.textContent('#load-text');
      expect(text).toMatch(/KiB · 3,100 of 4,600 splats · 2 \/ 3 files/);
      expect(Number(await page.getAttribute('#load-progress', 'value'))).toBeLessThan(1);
      expect(await page.getAttribute('li[data-id="layer-1"]', 'data-status')).toBe('loading');
      release();
      await page.waitForSelector('.viewer[data-state=ready]');
      expect((await readCanvas(page)).splatsDrawn).toBe(meta.splats);
      expect(await page.isHidden('#load')).toBe(true);
    } finally {
      release();
      await page.unroute('**/viewer-ref/layers/layer-1.spz');
    }
  });
});

describe('layers', () => {
  it('hiding a layer changes exactly the pixels it covered; showing it again restores the image', async () => {
    await openViewer(page, `${base}/scenes/viewer-ref#${camFragment(meta.pose)}&ui=0`);
    const all = await readCanvas(page);
    // what the far layer covers: it alone on the background
    await setVisible(page, 'layer-1', false);
    await setVisible(page, 'obj-thing', false);
    const farOnly = await readCanvas(page);
    await setVisible(page, 'layer-1', true);
    await setVisible(page, 'obj-thing', true);
    expect(pixelDiff(await readCanvas(page), all).every((d) => d <= 1)).toBe(true);

    const hidden = await setVisible(page, 'layer-0', false);
    expect(hidden.splatsDrawn).toBe(all.splatsDrawn - meta.layers['layer-0']);
    const withoutFar = await readCanvas(page);
    const changed = pixelDiff(all, withoutFar);
    const black = new Uint8Array(WIDTH * HEIGHT * 4);
    const covered = pixelDiff(farOnly, { ...farOnly, rgba: black });
    let outside = 0;
    let changedInside = 0;
    let coveredCount = 0;
    for (let i = 0; i < changed.length; i++) {
      if (covered[i] === 0 && changed[i] > 1) outside++;
      if (covered[i] > 2) {
        coveredCount++;
        if (changed[i] > 1) changedInside++;
      }
    }
    console.log(`layer-0 covers ${coveredCount} pixels; hiding it changed ${changedInside} of them and ${outside} outside it`);
    expect(outside).toBe(0);
    expect(changedInside).toBeGreaterThan(coveredCount * 0.3); // the rest is hidden behind the near layer
    // the layer's checkbox follows
    expect(await page.isChecked('li[data-id="layer-0"] input')).toBe(false);

    await setVisible(page, 'layer-0', true);
    const restored = await readCanvas(page);
    expect(restored.splatsDrawn).toBe(all.splatsDrawn);
    expect(pixelDiff(restored, all).filter((d) => d > 1).length).toBe(0);
  });

  it('a layer checkbox hides the layer from the next frame', async () => {
    await openViewer(page, `${base}/scenes/viewer-ref#${camFragment(meta.pose)}`);
    expect(await page.textContent('#layers')).toContain('far');
    expect(await page.textContent('#objects')).toContain('thing');
    const before = (await readCanvas(page)).splatsDrawn;
    await page.uncheck('li[data-id="layer-1"] input');
    const after = (await readCanvas(page)).splatsDrawn;
    expect(before - after).toBe(meta.layers['layer-1']);
  });
});

describe('navigation', () => {
  const origin: Pose = { position: [0, 0, 0], yaw: 0, pitch: 0, fovY: 60 };

  it('W moves forward (-Z at yaw 0), D to the right, E up; the pose is read back from the page', async () => {
    await openViewer(page, `${base}/scenes/viewer-ref#${camFragment(origin)}&ui=0`);
    await page.click('#view');
    let pose = await holdKeyUntil(page, 'KeyW', (p) => p.position[2] < -0.2);
    expect(pose.position[2]).toBeLessThan(-0.2);
    expect(Math.abs(pose.position[0])).toBeLessThan(1e-6);
    expect(pose.yaw).toBe(0);
    const z = (await poseAfterRelease(page)).position[2];
    await holdKeyUntil(page, 'KeyD', (p) => p.position[0] > 0.1);
    pose = await holdKeyUntil(page, 'KeyE', (p) => p.position[1] > 0.1);
    expect(pose.position[0]).toBeGreaterThan(0.1);
    expect(pose.position[1]).toBeGreaterThan(0.1);
    expect(pose.position[2]).toBeCloseTo(z, 6);
  });

  it('dragging the mouse looks around: right turns towards +X, down looks down', async () => {
    await openViewer(page, `${base}/scenes/viewer-ref#${camFragment(origin)}&ui=0`);
    const box = (await page.locator('#view').boundingBox())!;
    await page.mouse.move(box.x + 100, box.y + 100);
    await page.mouse.down();
    await page.mouse.move(box.x + 150, box.y + 130, { steps: 5 });
    await page.mouse.up();
    await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
    const pose = (await viewerState(page)).pose;
    expect(pose.yaw).toBeCloseTo(10, 3); // 50 px at 0.2 degrees per pixel
    expect(pose.pitch).toBeCloseTo(-6, 3);
    expect(pose.position).toEqual([0, 0, 0]);
  });

  it('keeps #cam= up to date while flying, and a URL with #cam= opens at that camera; ui=0 hides the overlays', async () => {
    await openViewer(page, `${base}/scenes/viewer-ref#${camFragment(origin)}&ui=0`);
    expect(await page.isHidden('.overlay')).toBe(true);
    await page.click('#view');
    await holdKeyUntil(page, 'KeyS', (p) => p.position[2] > 0.1);
    // the page's own frames can move the camera between the last read and the key's release, so the
    // flight ends at the pose read once the key is up; the throttled trailing write must carry that one
    const pose = await poseAfterRelease(page);
    const ended = pose.position[2];
    await page.waitForFunction((zEnd) => Math.abs(Number(location.hash.slice(5).split('&')[0].split(',')[2]) - zEnd) < 0.005, ended,
      { timeout: 10000 });
    const hash = new URL(page.url()).hash;
    expect(hash).toMatch(/^#cam=[-0-9.,]+&ui=0$/);
    const values = hash.slice(5).split('&')[0].split(',').map(Number);
    expect(values[2]).toBeCloseTo(pose.position[2], 2);
    expect(values[2]).toBeGreaterThan(0.1);
    const reopened = await openViewer(page, `${base}/scenes/viewer-ref${hash}`);
    expect(reopened.pose.position[2]).toBeCloseTo(values[2], 6);
    // editing the fragment applies without a reload
    await page.evaluate(() => (location.hash = '#cam=1,2,3,45,10,50'));
    await page.waitForSelector('.overlay:not([hidden]) #stats');
    expect((await viewerState(page)).pose).toEqual({ position: [1, 2, 3], yaw: 45, pitch: 10, fovY: 50 });
  });
});

describe('walking inside scene.json "walkable"', () => {
  // the reference bundle's scene.json with a 1 m x 1 m walkable square around the capture point (0.1 m cells)
  const square = () => {
    const bytes = new Uint8Array(Math.ceil(100 / 8));
    for (let k = 0; k < 100; k++) bytes[k >> 3] |= 0x80 >> (k & 7);
    return { plane_y: -1.6, cell: 0.1, origin: [-0.5, -0.5], size: [10, 10], cells: Buffer.from(bytes).toString('base64'),
      outline: [[[-0.45, -0.45], [0.45, -0.45], [0.45, 0.45], [-0.45, 0.45]]], area_m2: 1, camera_height: 1.6, source: 'estimated' };
  };

  /** hold `keys` until the pose is the same over 3 frames in a row (or 8 s pass): frame by frame, since
   * software rendering draws a few frames a second and the controls move by each frame's time */
  const holdUntilStill = (keys: string[]) => {
    let last = '';
    let same = 0;
    return holdKeysUntil(page, keys, (pose) => {
      const now = JSON.stringify(pose.position);
      same = now === last ? same + 1 : 0;
      last = now;
      return same >= 3;
    }, 8000);
  };

  it('G walks: W stops at the boundary, a push into it slides along, E stops at the eye band; flying is free again', async () => {
    await page.route('**/viewer-ref/scene.json', async (route) => {
      const manifest = await (await route.fetch()).json();
      await route.fulfill({ json: { ...manifest, walkable: square() } });
    });
    try {
      const state = await openViewer(page, `${base}/scenes/viewer-ref#cam=0,0,0,0,0,60&ui=0`);
      expect(state.walkable).toBe(true);
      await page.click('#view');
      await page.keyboard.press('KeyG');
      expect((await viewerState(page)).mode).toBe('walk');
      let pose = await holdUntilStill(['KeyW']); // stops: the region ends 0.5 m ahead
      expect(pose.position[2]).toBeLessThan(-0.45);
      expect(pose.position[2]).toBeGreaterThanOrEqual(-0.5);
      expect(pose.position[0]).toBeCloseTo(0, 6);
      pose = await holdUntilStill(['KeyW', 'KeyD']); // pushing diagonally into the edge slides along it to the corner
      expect(pose.position[0]).toBeGreaterThan(0.45);
      expect(pose.position[0]).toBeLessThan(0.5);
      expect(pose.position[2]).toBeGreaterThanOrEqual(-0.5);
      pose = await holdUntilStill(['KeyE']);
      expect(pose.position[1]).toBeCloseTo(0.5, 6); // camera height + 0.5 m above the floor
      await page.keyboard.press('KeyG');
      expect((await viewerState(page)).mode).toBe('fly');
      await page.keyboard.down('KeyW');
      await page.waitForFunction(() => (window as unknown as { strata: { viewer: { state(): { pose: { position: number[] } } } } }).strata.viewer.state().pose.position[2] < -0.8, undefined, { timeout: 6000 });
      await page.keyboard.up('KeyW'); // flying ignores the region
    } finally {
      await page.unroute('**/viewer-ref/scene.json');
    }
  });
});

describe('touch and the reset button', () => {
  it('one finger looks (the view follows the finger), two fingers pinching apart fly forward', async () => {
    const touch = await launchPage({ viewport: { width: WIDTH, height: HEIGHT }, hasTouch: true });
    try {
      await openViewer(touch.page, `${base}/scenes/viewer-ref#cam=0,0,0,0,0,60&ui=0`);
      const cdp = await touch.page.context().newCDPSession(touch.page);
      const send = (type: string, points: { x: number; y: number; id: number }[]) => cdp.send('Input.dispatchTouchEvent', { type, touchPoints: points } as never);
      const settle = () => touch.page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
      await send('touchStart', [{ x: 100, y: 100, id: 1 }]);
      for (let x = 110; x <= 150; x += 10) await send('touchMove', [{ x, y: 100, id: 1 }]);
      await send('touchEnd', []);
      await settle();
      let pose = (await viewerState(touch.page)).pose;
      expect(pose.yaw).toBeCloseTo(-10, 3); // 50 px at 0.2 degrees per pixel, dragging the world right turns left
      expect(pose.position).toEqual([0, 0, 0]);
      await send('touchStart', [{ x: 80, y: 100, id: 1 }, { x: 176, y: 100, id: 2 }]);
      for (let x = 186; x <= 216; x += 10) await send('touchMove', [{ x: 80, y: 100, id: 1 }, { x, y: 100, id: 2 }]);
      await send('touchEnd', []);
      await settle();
      pose = (await viewerState(touch.page)).pose;
      const forward = [Math.sin((pose.yaw * Math.PI) / 180), 0, -Math.cos((pose.yaw * Math.PI) / 180)];
      const along = pose.position.reduce((s, v, i) => s + v * forward[i], 0);
      expect(along).toBeGreaterThan(0.2);
    } finally {
      await touch.close();
    }
  });

  it('"Reset to capture point" returns to the origin looking down -Z', async () => {
    await openViewer(page, `${base}/scenes/viewer-ref#cam=1,2,3,45,10,50`);
    await page.click('#reset-view');
    expect((await viewerState(page)).pose).toEqual({ position: [0, 0, 0], yaw: 0, pitch: 0, fovY: 60 });
  });
});

describe('?url= files', () => {
  it.each(['ply_sh1', 'splat_basic', 'spz_v3_sh3'])('%s loads and renders', async (stem) => {
    const vector = JSON.parse(readFileSync(join(REPO, 'shared-formats', 'vectors', `${stem}.json`), 'utf8'));
    const p: number[] = vector.expected.positions;
    const centre = [0, 1, 2].map((a) => p.filter((_, i) => i % 3 === a).reduce((s, v) => s + v, 0) / vector.count);
    const extent = Math.max(...p.map((v, i) => Math.abs(v - centre[i % 3])));
    const pose: Pose = { position: [centre[0], centre[1], centre[2] + 3 * extent + 1], yaw: 0, pitch: 0, fovY: 70 };
    const state = await openViewer(page, `${base}/?url=${encodeURIComponent(`/scenes/vectors/${vector.file}`)}#${camFragment(pose)}`);
    expect(state.status).toBe('ready');
    expect(state.splatsLoaded).toBe(vector.count);
    const pixels = await readCanvas(page);
    expect(pixels.splatsDrawn).toBeGreaterThan(0);
    let lit = 0;
    for (let i = 0; i < pixels.width * pixels.height; i++) if (pixels.rgba[i * 4] + pixels.rgba[i * 4 + 1] + pixels.rgba[i * 4 + 2] > 30) lit++;
    expect(lit).toBeGreaterThan(20);
    expect(await page.getAttribute('#summary', 'data-count')).toBe(String(vector.count));
  });
});

describe('antialiased (mip-splatting) files', () => {
  // the rasterisers' low-pass, px^2, as the Python reference defines it (the viewer's REFERENCE is pinned to it)
  const LOW_PASS = Number(/^LOW_PASS = ([0-9.]+)/m.exec(readFileSync(join(REPO, 'server', 'strata', 'ops', 'rasterize_reference.py'), 'utf8'))![1]);
  it.each([['spz_v4_sh0', true], ['spz_v3_sh0', false]])('%s: opacity compensated for the low-pass: %s', async (stem, antialiased) => {
    const vector = JSON.parse(readFileSync(join(REPO, 'shared-formats', 'vectors', `${stem}.json`), 'utf8'));
    expect(vector.antialiased).toBe(antialiased);
    const p: number[] = vector.expected.positions;
    const centre = [0, 1, 2].map((a) => p.filter((_, i) => i % 3 === a).reduce((s, v) => s + v, 0) / vector.count);
    const extent = Math.max(...p.map((v, i) => Math.abs(v - centre[i % 3])));
    const pose: Pose = { position: [centre[0], centre[1], centre[2] + 3 * extent + 1], yaw: 0, pitch: 0, fovY: 70 };
    await openViewer(page, `${base}/?url=${encodeURIComponent(`/scenes/vectors/${vector.file}`)}#${camFragment(pose)}&ui=0`);
    type Item = { index: number; conic: number[]; opacity: number };
    const got = await page.evaluate(() => (window as unknown as { strata: { viewer: { projected(): Promise<Item[]> } } }).strata.viewer.projected());
    expect(got.length).toBeGreaterThan(0);
    for (const g of got) {
      const [a, b, c] = g.conic;
      const det = a * c - b * b; // of the inverse: 1 / det(cov)
      const [cxx, cxy, cyy] = [c / det, -b / det, a / det];
      const factor = antialiased ? Math.sqrt(((cxx - LOW_PASS) * (cyy - LOW_PASS) - cxy * cxy) / (cxx * cyy - cxy * cxy)) : 1;
      expect(g.opacity).toBeCloseTo(vector.expected.alphas[g.index] * factor, 5);
      if (antialiased) expect(factor).toBeLessThan(1);
    }
  });
});

describe('the error panel', () => {
  const errorText = async (url: string) => {
    await page.goto(url);
    await page.waitForSelector('#viewer-error:not([hidden])');
    return page.textContent('#viewer-error');
  };

  it('a damaged scene.json', async () => {
    const text = await errorText(`${base}/scenes/viewer-bad`);
    expect(text).toContain('scene description (scene.json) is damaged');
    expect(text).toContain('layers: must be array');
  });

  it('a missing layer file: says which, and still shows the rest', async () => {
    const text = await errorText(`${base}/scenes/viewer-missing`);
    expect(text).toContain('1 of 3 files could not be loaded');
    expect(text).toContain("layer 'near'");
    expect(text).toContain('could not be downloaded');
    const state = await viewerState(page);
    expect(state.splatsLoaded).toBe(meta.splats - meta.layers['layer-1']);
  });

  it('a missing ?url= file and a file that is not splats', async () => {
    expect(await errorText(`${base}/?url=${encodeURIComponent('/scenes/vectors/nope.spz')}`)).toContain('could not be downloaded');
    expect(await errorText(`${base}/?url=${encodeURIComponent('/scenes/vectors/spz_v3_sh0.json')}`)).toContain('not a splat file');
  });

  it('no such scene', async () => {
    expect(await errorText(`${base}/scenes/s-000000000000`)).toContain('no such scene');
  });

  it('no WebGPU in the browser, and WebGPU forced (without, the viewer falls back to WebGL2: webgl2.e2e.test.ts)', async () => {
    const plain = await launchPage({ viewport: { width: WIDTH, height: HEIGHT } });
    try {
      await plain.page.addInitScript(() => {
        delete (Navigator.prototype as { gpu?: unknown }).gpu;
      });
      await plain.page.goto(`${base}/scenes/viewer-ref?renderer=webgpu`);
      await plain.page.waitForSelector('#viewer-error:not([hidden])');
      const text = await plain.page.textContent('#viewer-error');
      expect(text).toContain('WebGPU is not available');
      expect(await plain.page.getAttribute('#viewer-error', 'data-kind')).toBe('webgpu');
    } finally {
      await plain.close();
    }
  });
});

describe('GPU radix sort against the CPU reference', () => {
  it.each([1, 255, 2047, 2049, 4097, 100_003])('%i keys', async (n) => {
    await page.goto(`${base}/`);
    const check = await page.evaluate((size) => (window as unknown as { strata: { sortCheck(n: number, seed: number): Promise<{ mismatches: number; sortedAscending: boolean; n: number; gpuMs: number }> } }).strata.sortCheck(size, size), n);
    expect(check.n).toBe(n);
    expect(check.sortedAscending).toBe(true);
    expect(check.mismatches).toBe(0);
  });
});
