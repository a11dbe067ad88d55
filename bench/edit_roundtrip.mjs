// Driver for bench/edit_roundtrip.py (run that, not this). Opens an editable scene in Strata's viewer in
// headless Chromium (SwiftShader, the e2e flags), drags the crate back and forth with mouse events on the
// canvas (`drags` times), then undoes `undos` edits with Ctrl+Z, and prints the viewer's own round-trip
// record as one JSON line: per edit, drag release (or key) -> the server's revision drawn, and the part
// spent waiting for the server's answer.
import { browserEnvironment } from './browser_env.mjs';
import { chromium } from 'playwright-core';

const [base, sceneId, poseJson, width, height, drags, undos] = process.argv.slice(2);
const pose = JSON.parse(poseJson);
const W = Number(width);
const H = Number(height);
const args = ['--headless=new', '--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update',
  '--disable-sync', '--enable-unsafe-webgpu', '--enable-features=Vulkan', '--use-angle=swiftshader', '--use-vulkan=swiftshader'];
const browser = await chromium.launch({ executablePath: process.env.STRATA_CHROMIUM ?? '/usr/bin/chromium', args, headless: true });
try {
  const page = await browser.newPage({ viewport: { width: W, height: H }, deviceScaleFactor: 1 });
  const cam = `cam=${pose.position.join(',')},${pose.yaw},${pose.pitch},${pose.fovY}`;
  await page.goto(`${base}/scenes/${sceneId}#${cam}&ui=0`);
  await page.waitForFunction(() => window.strata !== undefined);
  console.log(JSON.stringify({ environment: await browserEnvironment(browser, page) }));
  await page.evaluate(async () => {
    await window.strata.viewerReady;
    await window.strata.viewer.loaded;
    window.edit = await window.strata.viewer.editing;
    window.edit.setPollInterval(0);
  });
  const state = () => page.evaluate(() => window.edit.state());
  const settle = (n) => page.waitForFunction((k) => window.edit.state().roundTrips.length >= k && window.edit.state().pending === 0, n, { timeout: 60_000 });
  // where the crate is drawn: its centre, half a crate above its base
  const project = (p) => {
    const y = (pose.yaw * Math.PI) / 180, t = (pose.pitch * Math.PI) / 180;
    const r = [Math.cos(y), -Math.sin(y) * Math.sin(t), -Math.sin(y) * Math.cos(t), 0, Math.cos(t), -Math.sin(t), Math.sin(y), Math.cos(y) * Math.sin(t), Math.cos(y) * Math.cos(t)];
    const d = p.map((v, i) => v - pose.position[i]);
    const c = [0, 1, 2].map((k) => r[k] * d[0] + r[3 + k] * d[1] + r[6 + k] * d[2]);
    const f = H / 2 / Math.tan((pose.fovY * Math.PI) / 360);
    return [W / 2 + (f * c[0]) / -c[2], H / 2 - (f * c[1]) / -c[2]];
  };
  let done = 0;
  for (let i = 0; i < Number(drags); i++) {
    const crate = (await state()).entries.find((e) => e.id === 'obj-crate').transform.translation;
    const [x, y] = project([crate[0], crate[1] + 0.25, crate[2]]);
    const dx = i % 2 === 0 ? 40 : -40;
    await page.mouse.move(x, y);
    await page.mouse.down();
    for (let k = 1; k <= 4; k++) await page.mouse.move(x + (dx * k) / 4, y);
    await page.mouse.up();
    await settle(++done);
  }
  for (let i = 0; i < Number(undos); i++) {
    await page.keyboard.press('Control+KeyZ');
    await settle(++done);
  }
  // a frame with nothing edited, for comparison: the renderer's own cost here (SwiftShader)
  const idleFrames = await page.evaluate(async () => {
    const out = [];
    for (let i = 0; i < 10; i++) {
      const t = performance.now();
      await window.strata.viewer.frame();
      out.push(performance.now() - t);
    }
    return out;
  });
  const s = await state();
  console.log(JSON.stringify({ idleFrames, roundTrips: s.roundTrips, serverTimes: s.serverTimes, applyTimes: s.applyTimes, revision: s.revision, messages: s.messages.map((m) => m.kind) }));
} finally {
  await browser.close();
}
