// Driver for bench/viewer_render.py (run that, not this): opens each benchmark scene in headless
// Chromium (SwiftShader WebGPU, the e2e flags), turns the camera a little per frame so every frame
// re-projects and re-sorts, and prints one JSON line per scene: wall time per frame (submit -> GPU
// done), GPU timestamp times when the adapter has them, splats drawn.
import { chromium } from 'playwright-core';

const [base, scenesJson, width, height, frames] = process.argv.slice(2);
const scenes = JSON.parse(scenesJson);
const args = ['--headless=new', '--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update',
  '--disable-sync', '--enable-unsafe-webgpu', '--enable-features=Vulkan', '--use-angle=swiftshader', '--use-vulkan=swiftshader'];
const browser = await chromium.launch({ executablePath: process.env.STRATA_CHROMIUM ?? '/usr/bin/chromium', args, headless: true });
try {
  for (const scene of scenes) {
    const page = await browser.newPage({ viewport: { width: Number(width), height: Number(height) }, deviceScaleFactor: 1 });
    const t0 = Date.now();
    await page.goto(`${base}/scenes/${scene.id}#cam=0,0,0,0,0,60&ui=0`);
    await page.waitForFunction(() => window.strata?.viewer, null, { timeout: 600_000 });
    const result = await page.evaluate(async (n) => {
      const v = window.strata.viewer;
      await v.loaded;
      const loadedAt = performance.now();
      const wall = [], sort = [], gpu = [], pre = [], draw = [];
      let drawn = 0;
      for (let i = -3; i < n; i++) { // 3 warm-up frames
        const t = performance.now();
        const f = await v.setPose({ position: [0, 0, 0], yaw: i * 0.5, pitch: 0, fovY: 60 });
        const ms = performance.now() - t;
        const s = v.state();
        drawn = f.splatsDrawn;
        if (i >= 0) {
          wall.push(ms);
          if (s.gpuSortMs !== null) sort.push(s.gpuSortMs);
          if (s.gpuFrameMs !== null) gpu.push(s.gpuFrameMs);
          if (s.gpuPreprocessMs !== null) pre.push(s.gpuPreprocessMs);
          if (s.gpuDrawMs !== null) draw.push(s.gpuDrawMs);
        }
      }
      return { wall, sort, gpu, pre, draw, drawn, loaded: v.state().splatsLoaded, loadMs: loadedAt };
    }, Number(frames));
    result.pageLoadS = (Date.now() - t0) / 1000;
    console.log(JSON.stringify({ id: scene.id, splats: scene.splats, ...result }));
    await page.close();
  }
} finally {
  await browser.close();
}
