/** Helpers for driving the 3D viewer page (window.strata.viewer) from the browser tests. */
import type { Page } from 'playwright-core';

export interface Pose {
  position: [number, number, number];
  yaw: number;
  pitch: number;
  fovY: number;
}

export interface ViewerState {
  status: string;
  pose: Pose;
  /** 'fly' (free) or 'walk' (inside scene.json "walkable") */
  mode: 'fly' | 'walk';
  /** the scene has a walkable region */
  walkable: boolean;
  splatsDrawn: number;
  splatsLoaded: number;
  fps: number;
  error: string | null;
}

export interface Pixels {
  width: number;
  height: number;
  rgba: Uint8Array;
  splatsDrawn: number;
}

type Strata = {
  viewer: {
    state(): ViewerState;
    setPose(p: Pose): Promise<{ splatsDrawn: number }>;
    frame(): Promise<{ splatsDrawn: number }>;
    readPixels(): Promise<{ width: number; height: number; base64: string; splatsDrawn: number }>;
    setVisible(id: string, v: boolean): Promise<{ splatsDrawn: number }>;
    setMode(mode: 'fly' | 'walk'): Promise<{ splatsDrawn: number }>;
    loaded: Promise<void>;
  } | null;
  viewerReady: Promise<unknown>;
};
declare const window: { strata: Strata };

export const camFragment = (p: Pose) => `cam=${p.position.join(',')},${p.yaw},${p.pitch},${p.fovY}`;

/** Open a viewer URL and wait until every file has loaded (or the page reports an error). */
export async function openViewer(page: Page, url: string): Promise<ViewerState> {
  await page.goto('about:blank'); // a URL differing only in its fragment would not reload the page
  await page.goto(url);
  await page.waitForFunction(() => window.strata !== undefined);
  return page.evaluate(async () => {
    await window.strata.viewerReady;
    const v = window.strata.viewer;
    if (!v) throw new Error('the viewer did not start');
    await v.loaded;
    await v.frame();
    return v.state();
  });
}

export const viewerState = (page: Page) => page.evaluate(() => window.strata.viewer!.state());
export const setPose = (page: Page, pose: Pose) => page.evaluate((p) => window.strata.viewer!.setPose(p), pose);
export const setVisible = (page: Page, id: string, visible: boolean) => page.evaluate(([i, v]) => window.strata.viewer!.setVisible(i, v), [id, visible] as [string, boolean]);

export async function readCanvas(page: Page): Promise<Pixels> {
  const r = await page.evaluate(() => window.strata.viewer!.readPixels());
  return { width: r.width, height: r.height, rgba: new Uint8Array(Buffer.from(r.base64, 'base64')), splatsDrawn: r.splatsDrawn };
}

/** PSNR (dB) of 8-bit RGB canvas pixels against a float [H, W, 3] image in [0, 1] (clipped). */
export function psnr(canvas: Pixels, reference: Float32Array): number {
  let se = 0;
  const n = canvas.width * canvas.height;
  for (let i = 0; i < n; i++) {
    for (let c = 0; c < 3; c++) {
      const d = canvas.rgba[i * 4 + c] / 255 - Math.min(1, Math.max(0, reference[i * 3 + c]));
      se += d * d;
    }
  }
  return 10 * Math.log10(1 / (se / (n * 3)));
}

/** Per pixel: the largest channel difference between two canvases, in 8-bit levels. */
export function pixelDiff(a: Pixels, b: Pixels): Uint8Array {
  const out = new Uint8Array(a.width * a.height);
  for (let i = 0; i < out.length; i++) {
    out[i] = Math.max(Math.abs(a.rgba[i * 4] - b.rgba[i * 4]), Math.abs(a.rgba[i * 4 + 1] - b.rgba[i * 4 + 1]), Math.abs(a.rgba[i * 4 + 2] - b.rgba[i * 4 + 2]));
  }
  return out;
}
