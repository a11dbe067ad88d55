/**
 * WebXR in the browser tests: Meta's Immersive Web Emulation Runtime (the `iwer` package, pinned) injected
 * into the page before its scripts run, emulating a Meta Quest 3 (stereo, Touch Plus controllers), and
 * helpers to pose the headset and controllers and read the walkthrough's state (window.strata.viewer.xr).
 */
import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import type { Page } from 'playwright-core';
import type { Pixels, Pose } from './viewer';

const require = createRequire(import.meta.url);
const IWER_BUILD = require.resolve('iwer/build/iwer.min.js');

/** The emulated device as window.__xrDevice (an iwer XRDevice) and its runtime installed over navigator.xr. */
export async function installIwer(page: Page, ipd = 0.063): Promise<void> {
  const runtime = readFileSync(IWER_BUILD, 'utf8');
  await page.addInitScript({
    content: `${runtime}
;(() => {
  const device = new IWER.XRDevice(IWER.metaQuest3, { stereoEnabled: true, ipd: ${ipd} });
  device.installRuntime({ forceInstall: true });
  window.__xrDevice = device;
})();`,
  });
}

export type Vec3 = [number, number, number];
export type Quat = [number, number, number, number];

const rad = (d: number) => (d * Math.PI) / 180;

/** The rotation the viewer calls (yaw, pitch) (camera.ts: yaw from -Z towards +X, then pitch up), as xyzw. */
export function quatFromYawPitch(yaw: number, pitch: number): Quat {
  const a = -rad(yaw) / 2; // the viewer's positive yaw is a negative turn about +Y
  const b = rad(pitch) / 2;
  const [qy, wy] = [Math.sin(a), Math.cos(a)];
  const [qx, wx] = [Math.sin(b), Math.cos(b)];
  // q_yaw * q_pitch
  return [wy * qx, qy * wx, -qy * qx, wy * wx];
}

/** Rotate v about +Y by the viewer's yaw (degrees). */
export function yawRotate(yaw: number, v: Vec3): Vec3 {
  const c = Math.cos(rad(yaw));
  const s = Math.sin(rad(yaw));
  return [c * v[0] - s * v[2], v[1], s * v[0] + c * v[2]];
}

export function setHeadset(page: Page, position: Vec3, rotation: Quat): Promise<void> {
  return page.evaluate(([p, q]) => {
    const d = (window as unknown as { __xrDevice: { position: { set(...v: number[]): void }; quaternion: { set(...v: number[]): void } } }).__xrDevice;
    d.position.set(p[0], p[1], p[2]);
    d.quaternion.set(q[0], q[1], q[2], q[3]);
  }, [position, rotation] as [Vec3, Quat]);
}

type Controller = { position: { set(...v: number[]): void }; quaternion: { set(...v: number[]): void }; updateButtonValue(id: string, v: number): void; updateAxes(id: string, x: number, y: number): void };

export function setController(page: Page, hand: 'left' | 'right', position: Vec3, rotation: Quat): Promise<void> {
  return page.evaluate(([h, p, q]) => {
    const c = (window as unknown as { __xrDevice: { controllers: Record<string, Controller> } }).__xrDevice.controllers[h];
    c.position.set(p[0], p[1], p[2]);
    c.quaternion.set(q[0], q[1], q[2], q[3]);
  }, [hand, position, rotation] as [string, Vec3, Quat]);
}

export function pressTrigger(page: Page, hand: 'left' | 'right', value: number): Promise<void> {
  return page.evaluate(([h, v]) => (window as unknown as { __xrDevice: { controllers: Record<string, Controller> } }).__xrDevice.controllers[h].updateButtonValue('trigger', v), [hand, value] as [string, number]);
}

export function setStick(page: Page, hand: 'left' | 'right', x: number, y: number): Promise<void> {
  return page.evaluate(([h, sx, sy]) => (window as unknown as { __xrDevice: { controllers: Record<string, Controller> } }).__xrDevice.controllers[h].updateAxes('thumbstick', sx, sy), [hand, x, y] as [string, number, number]);
}

export interface XrInfo {
  frames: number;
  rig: { position: Vec3; yaw: number };
  head: Pose | null;
  views: number;
  splatsDrawn: number;
  sortedForFrame: boolean;
  selected: string | null;
  dragging: boolean;
}

type XrHandle = {
  info(): XrInfo | null;
  readEyes(): Promise<{ eye: string; viewport: { x: number; y: number; width: number; height: number }; base64: string }[]>;
  exit(): Promise<void>;
  selections: { id: string | null }[];
};
const xrOf = () => (window as unknown as { strata: { viewer: { xr: XrHandle } } }).strata.viewer.xr;

export const xrInfo = (page: Page) => page.evaluate(`(${xrOf.toString()})().info()`) as Promise<XrInfo | null>;

/** Wait until the walkthrough has drawn `n` more XR frames (SwiftShader draws ~2 a second here; a full suite
 * on 2 cores once took over 30 s for the first 3 after entering VR, so the wait is 60 s). */
export async function xrFrames(page: Page, n: number): Promise<XrInfo> {
  const start = (await xrInfo(page))?.frames ?? 0;
  await page.waitForFunction(`((${xrOf.toString()})().info()?.frames ?? 0) >= ${start + n}`, undefined, { timeout: 60_000 });
  return (await xrInfo(page))!;
}

/** Each eye's viewport from the XR layer's framebuffer, on a frame drawn with the sort for that frame. */
export async function readEyes(page: Page): Promise<{ eye: string; viewport: { x: number; y: number; width: number; height: number }; pixels: Pixels }[]> {
  const eyes = (await page.evaluate(`(${xrOf.toString()})().readEyes()`)) as { eye: string; viewport: { x: number; y: number; width: number; height: number }; base64: string }[];
  return eyes.map((e) => ({ eye: e.eye, viewport: e.viewport, pixels: { width: e.viewport.width, height: e.viewport.height, rgba: new Uint8Array(Buffer.from(e.base64, 'base64')), splatsDrawn: 0 } }));
}

/** PSNR (dB) between two 8-bit canvases' RGB. */
export function psnrPixels(a: Pixels, b: Pixels): number {
  let se = 0;
  const n = a.width * a.height;
  for (let i = 0; i < n; i++) {
    for (let c = 0; c < 3; c++) {
      const d = (a.rgba[i * 4 + c] - b.rgba[i * 4 + c]) / 255;
      se += d * d;
    }
  }
  return se === 0 ? Infinity : 10 * Math.log10(1 / (se / (n * 3)));
}
