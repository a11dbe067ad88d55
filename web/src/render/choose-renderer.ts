/**
 * Which renderer the viewer runs: WebGPU when `navigator.gpu` gives an adapter, else WebGL2 (which says
 * why). `?renderer=webgl2` or `?renderer=webgpu` forces one (tests, comparisons). A browser that can enter
 * immersive VR but has no XRGPUBinding gets WebGL2 from the start, so the same canvas can go into the
 * headset through an XRWebGLLayer (XRGPUBinding, WebXR over WebGPU, is not used yet: the WebGPU renderer
 * draws one symmetric view per canvas, and no browser here exposes the binding to test it against).
 */
import type { CameraPose } from '../camera/camera';
import type { SplatData } from '../format/splats';
import { SplatRenderer, WebGpuUnavailableError, type FrameInfo, type RenderStats } from './renderer';
import { WebGl2Renderer, type WebGl2Options } from './webgl2/webgl2-renderer';

/** What the page, the scene and the editor use of a renderer: both implement it, so no call site asks which one it has. */
export interface Renderer {
  readonly kind: 'webgpu' | 'webgl2';
  readonly canvas: HTMLCanvasElement;
  readonly stats: RenderStats;
  readonly cameraPose: CameraPose;
  /** resolves with a message when the GPU device / context is lost */
  readonly lost: Promise<string>;
  /** the renderer that can draw into an XRWebGLLayer (the WebGL2 one), null on WebGPU */
  readonly xr: WebGl2Renderer | null;
  onTick: ((dt: number) => boolean) | null;
  onFrame: ((stats: RenderStats) => void) | null;
  onError: ((message: string) => void) | null;
  onBeforeDraw: ((now: number) => void) | null;
  setPose(pose: CameraPose): void;
  setBackground(rgb: [number, number, number]): void;
  setModel(index: number, matrix: ArrayLike<number>, visible: boolean, fade?: number): void;
  setFade(index: number, fade: number): void;
  /** true when the frames drawn now include every shown model's Gaussians (a blend's clock waits for it) */
  drawsShown(): boolean;
  reserve(splats: number, shFloats: number): void;
  upload(splats: SplatData, model: number): { start: number; count: number };
  release(range: { start: number; count: number }): void;
  requestFrame(): void;
  nextFrame(): Promise<FrameInfo>;
  readPixels(): Promise<{ width: number; height: number; rgba: Uint8Array; splatsDrawn: number }>;
  /** the WebGPU preprocess output (tests); absent on WebGL2, which projects in its vertex shader */
  readProjected?(): Promise<{ count: number; bytes: ArrayBuffer }>;
  destroy(): void;
}

export type RendererChoice = 'auto' | 'webgpu' | 'webgl2';

export interface ChosenRenderer {
  renderer: Renderer;
  kind: 'webgpu' | 'webgl2';
  /** why WebGL2 was used when WebGPU was not asked for (null: WebGPU, or WebGL2 forced) */
  reason: string | null;
}

export function requestedRenderer(search: string): RendererChoice {
  const v = new URLSearchParams(search).get('renderer');
  if (v === null || v === '' || v === 'auto') return 'auto';
  if (v === 'webgpu' || v === 'webgl2') return v;
  throw new Error(`renderer=${v} is not a renderer: use webgpu, webgl2 or auto`);
}

/** true when the browser offers immersive VR (drawn through WebGL layers) */
export async function vrNeedsWebGl(): Promise<boolean> {
  const xr = navigator.xr;
  if (!xr) return false;
  return xr.isSessionSupported('immersive-vr').catch(() => false);
}

export async function createRenderer(canvas: HTMLCanvasElement, choice: RendererChoice, options: WebGl2Options = {}): Promise<ChosenRenderer> {
  if (choice === 'webgl2') return { renderer: WebGl2Renderer.create(canvas, options), kind: 'webgl2', reason: null };
  if (choice === 'auto' && (await vrNeedsWebGl())) {
    return { renderer: WebGl2Renderer.create(canvas, options), kind: 'webgl2', reason: 'this browser enters VR through WebGL' };
  }
  try {
    return { renderer: await SplatRenderer.create(canvas), kind: 'webgpu', reason: null };
  } catch (err) {
    if (choice === 'webgpu' || !(err instanceof WebGpuUnavailableError)) throw err;
    // the canvas has no context yet (SplatRenderer fails before getContext), so WebGL2 can take it
    return { renderer: WebGl2Renderer.create(canvas, options), kind: 'webgl2', reason: err.message };
  }
}
