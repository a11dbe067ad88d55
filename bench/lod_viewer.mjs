// Driver for bench/lod_viewer.py (run that, not this). For each scene and splat budget, opens the bundle in
// Strata's viewer in headless Chromium (the e2e flags: SwiftShader) with ?budget=, waits until the levels
// chosen for the view are drawn, then records the bytes fetched until the first frame, the bytes fetched in
// all, the Gaussians drawn, the wall time per frame while the camera turns 0.5 degree a frame, and the frame
// at the start pose (base64 RGBA) for the PSNR against the full-detail frame. Also reads the browser version
// and the GPU adapter from the page. Prints one JSON line per (scene, renderer, budget).
import { chromium } from 'playwright-core';
import { browserEnvironment } from './browser_env.mjs';

const [base, scenesJson, budgetsJson, renderersJson, width, height, frames] = process.argv.slice(2);
const FLAGS = ['--headless=new', '--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update',
  '--disable-sync', '--enable-unsafe-webgpu', '--enable-features=Vulkan', '--use-angle=swiftshader', '--use-vulkan=swiftshader'];
const POSE = { position: [0.3, 0.1, 0.2], yaw: 20, pitch: -5, fovY: 60 };
const median = (v) => (v.length ? [...v].sort((a, b) => a - b)[Math.floor(v.length / 2)] : null);

const browser = await chromium.launch({ executablePath: process.env.STRATA_CHROMIUM ?? '/usr/bin/chromium', args: FLAGS, headless: true });
const page = await browser.newPage({ viewport: { width: Number(width), height: Number(height) }, deviceScaleFactor: 1 });
await page.goto(`${base}/`);
console.log(JSON.stringify({ env: await browserEnvironment(browser, page) }));

for (const scene of JSON.parse(scenesJson)) {
  for (const renderer of JSON.parse(renderersJson)) {
    for (const budget of JSON.parse(budgetsJson)) {
      await page.goto('about:blank');
      const t0 = Date.now();
      const cam = `cam=${POSE.position.join(',')},${POSE.yaw},${POSE.pitch},${POSE.fovY}`;
      await page.goto(`${base}/scenes/${scene}?renderer=${renderer}&budget=${budget}#${cam}&ui=0`);
      await page.waitForFunction(() => window.strata !== undefined);
      const r = await page.evaluate(async ({ n, pose }) => {
        await window.strata.viewerReady;
        const v = window.strata.viewer;
        await v.loaded;
        await v.lodSettled();
        const loaded = v.state();
        const shot = await v.readPixels();
        const wall = [];
        for (let i = 1; i <= n; i++) {
          const t = performance.now();
          await v.setPose({ ...pose, yaw: pose.yaw + 0.5 * i });
          wall.push(performance.now() - t);
        }
        const s = v.state();
        return { loaded, wall, drawn: shot.splatsDrawn, width: shot.width, height: shot.height, base64: shot.base64, gpuFrameMs: s.gpuFrameMs };
      }, { n: Number(frames), pose: POSE });
      const s = r.loaded;
      console.log(JSON.stringify({
        scene, renderer, budget, loadS: (Date.now() - t0) / 1000, firstFrameBytes: s.firstFrameBytes, bytesLoaded: s.bytesLoaded, lodSplats: s.lodSplats,
        levels: s.levels, splatsLoaded: s.splatsLoaded, drawn: r.drawn, wall: r.wall, frameMs: median(r.wall), gpuFrameMs: r.gpuFrameMs, error: s.error,
        width: r.width, height: r.height, base64: r.base64,
      }));
    }
  }
}
await browser.close();
