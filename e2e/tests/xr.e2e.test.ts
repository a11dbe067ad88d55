/**
 * The WebXR walkthrough under Meta's emulation runtime (iwer, Meta Quest 3 profile): Enter VR starts a
 * session on the WebGL2 path; both eyes are drawn, each eye's viewport read back from the XR layer's
 * framebuffer matches the desktop WebGL2 render from that eye's pose (worked out here from the emulated
 * headset's pose, the IPD and the rig); moving the headset changes the view; thumbsticks move and turn;
 * a controller ray selects the object it points at.
 */
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import type { Page } from 'playwright-core';
import { afterAll, beforeAll, describe, expect, inject, it } from 'vitest';
import { launchPage } from '../src/browser';
import { camFragment, openViewer, readCanvas, setPose, type Pixels, type Pose } from '../src/viewer';
import { installIwer, pressTrigger, psnrPixels, quatFromYawPitch, readEyes, setController, setHeadset, setStick, xrFrames, xrInfo, yawRotate, type Vec3 } from '../src/xr';

const base = inject('baseUrl');
const dataDir = inject('dataDir');
const WIDTH = 256;
const HEIGHT = 192;
const IPD = 0.063;
const FOV = 90; // iwer's default vertical field of view (pi / 2)
const HEAD0: Vec3 = [0, 1.6, 0]; // iwer's default headset position (local-floor)
let meta: { pose: Pose; splats: number };
let xr: { page: Page; close: () => Promise<void> };
let desk: { page: Page; close: () => Promise<void> };

beforeAll(async () => {
  meta = JSON.parse(readFileSync(join(dataDir, 'viewer-ref.reference.json'), 'utf8'));
  xr = await launchPage({ viewport: { width: WIDTH, height: HEIGHT }, deviceScaleFactor: 1 });
  await installIwer(xr.page, IPD);
  // the desktop reference: the same WebGL2 renderer, one eye's size, no XR
  desk = await launchPage({ viewport: { width: WIDTH / 2, height: HEIGHT }, deviceScaleFactor: 1 });
  await openViewer(desk.page, `${base}/scenes/viewer-ref?renderer=webgl2#${camFragment(meta.pose)}&ui=0`);
});

afterAll(async () => {
  await xr?.close();
  await desk?.close();
});

/** The eyes' desktop poses for a headset at tracking position `head`, turned by `headYaw`, under a rig of yaw `rigYaw` placing HEAD0 at `start`. */
function eyePoses(start: Vec3, rigYaw: number, head: Vec3, headYaw: number): Pose[] {
  const d = yawRotate(rigYaw, [head[0] - HEAD0[0], head[1] - HEAD0[1], head[2] - HEAD0[2]]);
  const centre: Vec3 = [start[0] + d[0], start[1] + d[1], start[2] + d[2]];
  const right = yawRotate(rigYaw + headYaw, [1, 0, 0]);
  return [-1, 1].map((side) => ({
    position: centre.map((c, i) => c + (side * IPD) / 2 * right[i]) as Vec3,
    yaw: rigYaw + headYaw, pitch: 0, fovY: FOV,
  }));
}

async function desktopRender(pose: Pose): Promise<Pixels> {
  await setPose(desk.page, pose);
  return readCanvas(desk.page);
}

describe('WebXR walkthrough (iwer, Meta Quest 3)', () => {
  it('offers Enter VR on the WebGL2 path, and entering starts a stereo session', async () => {
    const state = await openViewer(xr.page, `${base}/scenes/viewer-ref#${camFragment(meta.pose)}`);
    expect(state.status).toBe('ready');
    expect(await xr.page.getAttribute('.viewer', 'data-renderer')).toBe('webgl2');
    expect(await xr.page.textContent('#renderer-path')).toContain('enters VR through WebGL');
    await xr.page.waitForSelector('#enter-vr:not([hidden])');
    await xr.page.click('#enter-vr');
    const info = await xrFrames(xr.page, 3);
    expect(info.views).toBe(2);
    expect(info.splatsDrawn).toBeGreaterThan(meta.splats * 0.5);
    // the rig put the emulated head where the desktop camera was, facing its yaw (pitch is the head's own)
    expect(info.head!.position.map((v, i) => Math.abs(v - meta.pose.position[i])).every((d) => d < 1e-4)).toBe(true);
    expect(info.head!.yaw).toBeCloseTo(meta.pose.yaw, 3);
    expect(await xr.page.textContent('#enter-vr')).toBe('Exit VR');
  });

  it("each eye's viewport in the XR framebuffer is the desktop render from that eye's pose", async () => {
    const eyes = await readEyes(xr.page);
    expect(eyes.map((e) => e.eye)).toEqual(['left', 'right']);
    expect(eyes.map((e) => e.viewport)).toEqual([{ x: 0, y: 0, width: WIDTH / 2, height: HEIGHT }, { x: WIDTH / 2, y: 0, width: WIDTH / 2, height: HEIGHT }]);
    const poses = eyePoses(meta.pose.position, meta.pose.yaw, HEAD0, 0);
    const refs = [await desktopRender(poses[0]), await desktopRender(poses[1])];
    const same = [psnrPixels(eyes[0].pixels, refs[0]), psnrPixels(eyes[1].pixels, refs[1])];
    const crossed = psnrPixels(eyes[0].pixels, refs[1]);
    console.log(`XR eyes vs desktop WebGL2 from the eye poses: left ${same[0].toFixed(2)} dB, right ${same[1].toFixed(2)} dB; left eye vs the right eye's pose ${crossed.toFixed(2)} dB`);
    expect(Math.min(...same)).toBeGreaterThanOrEqual(35);
    // the two eyes really are 63 mm apart: each matches its own pose better than the other's
    expect(crossed).toBeLessThan(Math.min(...same) - 5);
  });

  it('moving and turning the emulated headset moves the view', async () => {
    const before = await readEyes(xr.page);
    const head: Vec3 = [0.25, 1.5, -0.3];
    const headYaw = -20;
    await setHeadset(xr.page, head, quatFromYawPitch(headYaw, 0));
    await xrFrames(xr.page, 3);
    const after = await readEyes(xr.page);
    expect(psnrPixels(before[0].pixels, after[0].pixels)).toBeLessThan(25);
    const poses = eyePoses(meta.pose.position, meta.pose.yaw, head, headYaw);
    const db = [psnrPixels(after[0].pixels, await desktopRender(poses[0])), psnrPixels(after[1].pixels, await desktopRender(poses[1]))];
    console.log(`after moving the headset: left ${db[0].toFixed(2)} dB, right ${db[1].toFixed(2)} dB vs the desktop render`);
    expect(Math.min(...db)).toBeGreaterThanOrEqual(35);
    const info = await xrInfo(xr.page);
    expect(info!.head!.yaw).toBeCloseTo(meta.pose.yaw + headYaw, 3);
  });

  it('the right controller ray selects the object it points at, and nothing when it points away', async () => {
    const info = (await xrInfo(xr.page))!;
    const rig = info.rig;
    // obj-thing's centre: local (0, 0.3, 0) under translation (-0.6, -0.3, -4.2), a 45 degree turn about +Y, scale 1.4
    const s = 1.4 * 0.3;
    const target: Vec3 = [-0.6, -0.3 + s, -4.2];
    const origin = info.head!.position as Vec3;
    const dir = target.map((t, i) => t - origin[i]);
    const yaw = (Math.atan2(dir[0], -dir[2]) * 180) / Math.PI;
    const pitch = (Math.atan2(dir[1], Math.hypot(dir[0], dir[2])) * 180) / Math.PI;
    // world -> tracking: undo the rig
    const rel: Vec3 = [origin[0] - rig.position[0], origin[1] - rig.position[1], origin[2] - rig.position[2]];
    const tracking = yawRotate(-rig.yaw, rel);
    await setController(xr.page, 'right', tracking, quatFromYawPitch(yaw - rig.yaw, pitch));
    // what the editing module would hook: drags while held, then the release
    await xr.page.evaluate(() => {
      const w = window as unknown as { drags: number; released: string | null; strata: { viewer: { xr: { listener: object } } } };
      w.drags = 0;
      w.released = null;
      w.strata.viewer.xr.listener = { onDrag: () => w.drags++, onRelease: (id: string) => (w.released = id) };
    });
    await xrFrames(xr.page, 2);
    await pressTrigger(xr.page, 'right', 1);
    let now = await xrFrames(xr.page, 2);
    expect(now.selected).toBe('obj-thing');
    expect(now.dragging).toBe(true);
    await pressTrigger(xr.page, 'right', 0);
    now = await xrFrames(xr.page, 2);
    expect(now.dragging).toBe(false);
    const hooks = await xr.page.evaluate(() => ({ drags: (window as unknown as { drags: number }).drags, released: (window as unknown as { released: string | null }).released }));
    expect(hooks.drags).toBeGreaterThan(0);
    expect(hooks.released).toBe('obj-thing');
    // straight up: no object there
    await setController(xr.page, 'right', tracking, quatFromYawPitch(0, 89));
    await xrFrames(xr.page, 2);
    await pressTrigger(xr.page, 'right', 1);
    now = await xrFrames(xr.page, 2);
    expect(now.selected).toBe(null);
    await pressTrigger(xr.page, 'right', 0);
    const log = await xr.page.evaluate(() => (window as unknown as { strata: { viewer: { xr: { selections: { id: string | null }[] } } } }).strata.viewer.xr.selections.map((x) => x.id));
    expect(log).toEqual(['obj-thing', null]);
  });

  it('the left stick walks along the head direction; the right stick snap-turns 30 degrees about the head', async () => {
    const start = (await xrInfo(xr.page))!;
    await setStick(xr.page, 'left', 0, -1);
    await xrFrames(xr.page, 10);
    await setStick(xr.page, 'left', 0, 0);
    const moved = await xrFrames(xr.page, 2);
    const d = moved.head!.position.map((v, i) => v - start.head!.position[i]);
    const h = (start.head!.yaw * Math.PI) / 180;
    const along = d[0] * Math.sin(h) - d[2] * Math.cos(h);
    expect(along).toBeGreaterThan(0.05);
    expect(Math.abs(d[1])).toBeLessThan(1e-4);
    expect(Math.abs(d[0] * Math.cos(h) + d[2] * Math.sin(h))).toBeLessThan(1e-3 + along * 1e-3); // no sideways drift
    await setStick(xr.page, 'right', 1, 0);
    await xrFrames(xr.page, 3);
    await setStick(xr.page, 'right', 0, 0);
    const turned = await xrFrames(xr.page, 2);
    expect(turned.head!.yaw - moved.head!.yaw).toBeCloseTo(30, 3);
    expect(turned.head!.position.map((v, i) => Math.abs(v - moved.head!.position[i])).every((x) => x < 1e-4)).toBe(true);
  });

  it('Exit VR ends the session and the desktop view continues from where the head was', async () => {
    const last = (await xrInfo(xr.page))!;
    await xr.page.evaluate(() => (document.querySelector('#enter-vr') as HTMLButtonElement).click());
    await xr.page.waitForFunction(() => document.querySelector('#enter-vr')?.textContent === 'Enter VR');
    const pose = await xr.page.evaluate(() => (window as unknown as { strata: { viewer: { state(): { pose: Pose } } } }).strata.viewer.state().pose);
    expect(pose.yaw).toBeCloseTo(last.head!.yaw, 3);
    expect(pose.position.map((v, i) => Math.abs(v - last.head!.position[i])).every((x) => x < 0.05)).toBe(true);
  });

  it('with scene.json "walkable", the left stick keeps the head over walkable cells', async () => {
    // a 1 m x 1 m square around the capture point (0.1 m cells); the reference pose (0.15, 0.1, 0.4) is inside it
    const bytes = new Uint8Array(Math.ceil(100 / 8));
    for (let k = 0; k < 100; k++) bytes[k >> 3] |= 0x80 >> (k & 7);
    const walkable = { plane_y: -1.6, cell: 0.1, origin: [-0.5, -0.5], size: [10, 10], cells: Buffer.from(bytes).toString('base64'),
      outline: [], area_m2: 1, camera_height: 1.6, source: 'estimated' };
    await xr.page.route('**/viewer-ref/scene.json', async (route) => {
      await route.fulfill({ json: { ...(await (await route.fetch()).json()), walkable } });
    });
    try {
      await openViewer(xr.page, `${base}/scenes/viewer-ref#${camFragment(meta.pose)}`);
      await xr.page.waitForSelector('#enter-vr:not([hidden])');
      await xr.page.click('#enter-vr');
      const start = await xrFrames(xr.page, 3);
      await setStick(xr.page, 'left', 0, -1);
      await xrFrames(xr.page, 40);
      const info = await xrFrames(xr.page, 40); // >= 1.3 s of frames: 2 m at the stick's 1.5 m/s, well past the far edge
      await setStick(xr.page, 'left', 0, 0);
      const [x, , z] = info.head!.position;
      expect(start.head!.position[2]).toBeCloseTo(meta.pose.position[2], 3);
      expect(z).toBeLessThan(-0.4); // it walked to the edge ...
      expect(z).toBeGreaterThanOrEqual(-0.5); // ... and stopped at the edge
      expect(Math.abs(x)).toBeLessThan(0.5);
      await xr.page.evaluate(() => (document.querySelector('#enter-vr') as HTMLButtonElement).click());
      await xr.page.waitForFunction(() => document.querySelector('#enter-vr')?.textContent === 'Enter VR');
    } finally {
      await xr.page.unroute('**/viewer-ref/scene.json');
    }
  }, 240_000);
});
