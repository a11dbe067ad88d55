// Driver for bench/viewer_render.py (run that, not this). Opens each benchmark file in headless Chromium
// (SwiftShader, the e2e flags) three times: in Strata's viewer (?url=…) on its WebGPU and its WebGL2 path, and in the anchor, gsplat.js
// 1.2.9 (WebGL2, sort in a WASM worker), served by a small static server here. The camera turns half a
// degree per frame, so each frame re-projects (and in Strata re-sorts) everything. Prints one JSON line
// per (viewer, file).
import { browserEnvironment } from './browser_env.mjs';
import { readFileSync } from 'node:fs';
import { createServer } from 'node:http';
import { join, normalize } from 'node:path';
import { chromium } from 'playwright-core';

const [strataBase, dataDir, scenesJson, width, height, frames] = process.argv.slice(2);
const scenes = JSON.parse(scenesJson);
const W = Number(width);
const H = Number(height);
const N = Number(frames);
const FOV = 60;
const GSPLAT = new URL('../node_modules/gsplat/dist/index.es.js', import.meta.url);

const ANCHOR_PAGE = `<!doctype html><html><body style="margin:0;overflow:hidden;background:#000">
<canvas id="c" style="width:100vw;height:100vh;display:block"></canvas>
<script>
// count the sort worker's answers, so a frame can wait for the order its camera asked for
const NativeWorker = window.Worker;
window.workerAnswers = 0;
window.workerWaiters = [];
window.Worker = class extends NativeWorker {
  constructor(...a) {
    super(...a);
    this.addEventListener('message', () => { window.workerAnswers++; window.workerWaiters.splice(0).forEach((w) => w()); });
  }
};
</script>
<script type="module">
import * as SPLAT from '/gsplat.js';
const canvas = document.getElementById('c');
const renderer = new SPLAT.WebGLRenderer(canvas);
const scene = new SPLAT.Scene();
const camera = new SPLAT.Camera();
window.anchor = {
  load: async (url) => { await SPLAT.Loader.LoadAsync(url, scene); },
  // camera change -> sort request -> the worker's sorted order -> draw -> GPU done (sort + render, like Strata's frame)
  frame: async (yawDeg) => {
    const t = performance.now();
    camera.rotation = SPLAT.Quaternion.FromEuler(new SPLAT.Vector3(0, yawDeg * Math.PI / 180, 0));
    const f = canvas.height / 2 / Math.tan(${FOV / 2} * Math.PI / 180);
    camera.data.fx = f;
    camera.data.fy = f;
    const sorted = new Promise((r) => { window.workerWaiters.push(() => r(true)); setTimeout(() => r(false), 20000); });
    renderer.render(scene, camera);
    const answered = await sorted;
    renderer.render(scene, camera);
    const gl = renderer.gl;
    const px = new Uint8Array(gl.drawingBufferWidth * gl.drawingBufferHeight * 4);
    gl.readPixels(0, 0, gl.drawingBufferWidth, gl.drawingBufferHeight, gl.RGBA, gl.UNSIGNED_BYTE, px); // waits for the GPU
    const ms = performance.now() - t;
    let lit = 0;
    for (let i = 0; i < px.length; i += 4) if (px[i] + px[i + 1] + px[i + 2] > 0) lit++;
    return { ms, answered, lit };
  },
};
</script></body></html>`;

function serveAnchor() {
  const server = createServer((req, res) => {
    const path = new URL(req.url, 'http://x').pathname;
    try {
      if (path === '/anchor.html') return res.writeHead(200, { 'Content-Type': 'text/html' }).end(ANCHOR_PAGE);
      if (path === '/gsplat.js') {
        const js = readFileSync(GSPLAT);
        return res.writeHead(200, { 'Content-Type': 'text/javascript' }).end(js);
      }
      const file = normalize(join(dataDir, path));
      if (!file.startsWith(normalize(dataDir))) return res.writeHead(403).end();
      const bytes = readFileSync(file);
      return res.writeHead(200, { 'Content-Type': 'application/octet-stream' }).end(bytes);
    } catch {
      return res.writeHead(404).end();
    }
  });
  return new Promise((resolve) => server.listen(0, '127.0.0.1', () => resolve(server)));
}

const args = ['--headless=new', '--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update',
  '--disable-sync', '--enable-unsafe-webgpu', '--enable-features=Vulkan', '--use-angle=swiftshader', '--use-vulkan=swiftshader'];
const browser = await chromium.launch({ executablePath: process.env.STRATA_CHROMIUM ?? '/usr/bin/chromium', args, headless: true });
const anchorServer = await serveAnchor();
const anchorBase = `http://127.0.0.1:${anchorServer.address().port}`;
const median = (v) => [...v].sort((a, b) => a - b)[Math.floor(v.length / 2)];
try {
  for (const scene of scenes) {
    // Strata, on each of its renderer paths (WebGPU; WebGL2 with the worker sort)
    let page;
    let t0;
    for (const path of ['webgpu', 'webgl2']) {
    page = await browser.newPage({ viewport: { width: W, height: H }, deviceScaleFactor: 1 });
    t0 = Date.now();
    await page.goto(`${strataBase}/?renderer=${path}&url=${encodeURIComponent(scene.url)}#cam=0,0,0,0,0,${FOV}&ui=0`);
    await page.waitForFunction(() => window.strata?.viewerReady);
    await page.evaluate(async () => (await window.strata.viewerReady).loaded);
    const strataLoadS = (Date.now() - t0) / 1000;
    if (scene === scenes[0]) console.log(JSON.stringify({ environment: await browserEnvironment(browser, page), path }));
    const strata = await page.evaluate(async (n) => {
      const v = await window.strata.viewerReady;
      const wall = [], sort = [], gpu = [], pre = [], draw = [];
      let drawn = 0;
      for (let i = -3; i < n; i++) { // 3 warm-up frames
        const t = performance.now();
        const f = await v.setPose({ position: [0, 0, 0], yaw: i * 0.5, pitch: 0, fovY: 60 });
        const ms = performance.now() - t;
        const s = v.state();
        drawn = f.splatsDrawn;
        if (i < 0) continue;
        wall.push(ms);
        if (s.gpuSortMs !== null) sort.push(s.gpuSortMs);
        if (s.gpuFrameMs !== null) gpu.push(s.gpuFrameMs);
        if (s.gpuPreprocessMs !== null) pre.push(s.gpuPreprocessMs);
        if (s.gpuDrawMs !== null) draw.push(s.gpuDrawMs);
      }
      return { wall, sort, gpu, pre, draw, drawn, loaded: v.state().splatsLoaded };
    }, N);
    console.log(JSON.stringify({ viewer: path === 'webgpu' ? 'strata' : 'strata-webgl2', splats: scene.splats, loadS: strataLoadS, ...strata, median: median(strata.wall) }));
    await page.close();
    }

    // anchor: gsplat.js
    page = await browser.newPage({ viewport: { width: W, height: H }, deviceScaleFactor: 1 });
    t0 = Date.now();
    await page.goto(`${anchorBase}/anchor.html`);
    await page.waitForFunction(() => window.anchor);
    await page.evaluate((url) => window.anchor.load(url), scene.url);
    const loadS = (Date.now() - t0) / 1000;
    const anchor = await page.evaluate(async (n) => {
      const wall = [];
      let unanswered = 0;
      let lit = 0;
      for (let i = -3; i < n; i++) {
        const f = await window.anchor.frame(i * 0.5);
        if (i < 0) continue;
        wall.push(f.ms);
        if (!f.answered) unanswered++;
        lit = f.lit;
      }
      return { wall, unanswered, lit };
    }, N);
    console.log(JSON.stringify({ viewer: 'gsplat', splats: scene.splats, loadS, ...anchor, median: median(anchor.wall) }));
    await page.close();
  }
} finally {
  anchorServer.close();
  await browser.close();
}
