/**
 * The WebGPU splat renderer: per frame, preprocess (project + cull + key) -> GPU radix sort -> instanced
 * draw -> composite, all in one command buffer, sized by GPU-side counts (no CPU readback in the frame).
 * Frames are drawn on demand (camera moved, splats arrived, a model changed, the canvas resized).
 *
 * Bind groups by how often they change: 0 camera (every frame), 1 scene (when buffers grow),
 * 2 preprocess outputs / draw inputs (when capacity grows). Owns every GPU resource: call destroy().
 */
import { focalPixels, viewMatrix, type CameraPose } from '../camera/camera';
import { SplatDrawPass } from './draw/splat-draw';
import { CAMERA, PROJECTED, packCamera } from './gpu-layout';
import { PreprocessPass } from './preprocess/preprocess';
import { GpuRadixSort } from './sort/radix-sort';
import { SplatStore, type SplatRange, type SplatUpload } from './splat-store';

export const NEAR = 0.05; // metres, the reference rasteriser's near plane

export class WebGpuUnavailableError extends Error {
  override readonly name = 'WebGpuUnavailableError';
}

export interface FrameInfo {
  /** Gaussians that passed culling in that frame (the instances drawn) */
  splatsDrawn: number;
  width: number;
  height: number;
}

export interface RenderStats {
  fps: number;
  splatsDrawn: number;
  splatsLoaded: number;
  /** GPU times of the passes, ms, when timestamp queries exist */
  preprocessMs: number | null;
  sortMs: number | null;
  drawMs: number | null;
  /** GPU time of preprocess + sort + draw, ms, when timestamp queries exist */
  frameMs: number | null;
}

interface Timing {
  querySet: GPUQuerySet;
  resolve: GPUBuffer;
  staging: GPUBuffer;
  busy: boolean;
}

export class SplatRenderer {
  readonly kind = 'webgpu' as const;
  /** WebXR draws through the WebGL2 renderer only */
  readonly xr = null;
  readonly store: SplatStore;
  /** resolves with a message if the GPU device is lost (not when destroy() ends it) */
  readonly lost: Promise<string>;
  readonly stats: RenderStats = { fps: 0, splatsDrawn: 0, splatsLoaded: 0, preprocessMs: null, sortMs: null, drawMs: null, frameMs: null };
  /** called before each animation frame with the seconds since the last; return true to draw a frame */
  onTick: ((dt: number) => boolean) | null = null;
  onFrame: ((stats: RenderStats) => void) | null = null;
  /** called as each frame starts (level-of-detail blends step here) */
  onBeforeDraw: ((now: number) => void) | null = null;
  /** the first GPU validation / out-of-memory error (a bug or an exhausted GPU: the page should say so) */
  onError: ((message: string) => void) | null = null;
  private reportedError = false;
  private pose: CameraPose = { position: [0, 0, 0], yaw: 0, pitch: 0, fovY: 60 };
  private readonly context: GPUCanvasContext;
  private readonly format: GPUTextureFormat;
  private readonly cameraBuffer: GPUBuffer;
  private readonly cameraGroup: GPUBindGroup;
  private readonly cameraBytes = new ArrayBuffer(CAMERA.size);
  private readonly preprocess: PreprocessPass;
  private readonly draw: SplatDrawPass;
  private sort: GpuRadixSort | null = null;
  private sceneGroup: GPUBindGroup | null = null;
  private sceneGeneration = -1;
  private readonly countStaging: GPUBuffer;
  private countBusy = false;
  private readonly timing: Timing | null;
  private dirty = true;
  private frameWaiters: ((info: FrameInfo) => void)[] = [];
  private rafId = 0;
  private lastTick = 0;
  private frameTimes: number[] = [];
  private lastCountRead = 0;
  private readonly resizeObserver: ResizeObserver;
  private destroyed = false;

  static async create(canvas: HTMLCanvasElement): Promise<SplatRenderer> {
    if (!('gpu' in navigator) || !navigator.gpu) {
      throw new WebGpuUnavailableError('This browser does not offer WebGPU, which the 3D viewer needs. Use a recent Chrome, Edge or Safari, or enable WebGPU in the browser settings.');
    }
    const adapter = await navigator.gpu.requestAdapter({ powerPreference: 'high-performance' }).catch(() => null);
    if (!adapter) throw new WebGpuUnavailableError('WebGPU is switched on in this browser, but no graphics adapter is available to it (the GPU may be blocklisted or its driver too old).');
    const timestamps = adapter.features.has('timestamp-query');
    const device = await adapter.requestDevice({
      label: 'strata',
      requiredFeatures: timestamps ? ['timestamp-query'] : [],
      requiredLimits: {
        maxStorageBufferBindingSize: adapter.limits.maxStorageBufferBindingSize,
        maxBufferSize: adapter.limits.maxBufferSize,
      },
    }).catch((err: Error) => {
      throw new WebGpuUnavailableError(`The graphics adapter refused to start WebGPU: ${err.message}`);
    });
    return new SplatRenderer(canvas, device);
  }

  private constructor(
    readonly canvas: HTMLCanvasElement,
    readonly device: GPUDevice,
  ) {
    this.lost = new Promise((resolve) => {
      void device.lost.then((info) => {
        if (info.reason !== 'destroyed') resolve(info.message || 'the GPU stopped responding');
      });
    });
    device.addEventListener('uncapturederror', (event) => {
      const message = (event as GPUUncapturedErrorEvent).error.message;
      console.error(`WebGPU: ${message}`);
      if (!this.reportedError) this.onError?.(message);
      this.reportedError = true;
    });
    this.context = canvas.getContext('webgpu') as GPUCanvasContext;
    if (!this.context) throw new WebGpuUnavailableError('The page could not get a WebGPU drawing surface for its canvas.');
    this.format = navigator.gpu.getPreferredCanvasFormat();
    this.context.configure({ device, format: this.format, alphaMode: 'opaque', usage: GPUTextureUsage.RENDER_ATTACHMENT | GPUTextureUsage.COPY_SRC });
    const maxBytes = Math.min(device.limits.maxStorageBufferBindingSize, device.limits.maxBufferSize);
    this.store = new SplatStore(device, maxBytes);
    const cameraLayout = device.createBindGroupLayout({
      label: 'camera',
      entries: [{ binding: 0, visibility: GPUShaderStage.COMPUTE | GPUShaderStage.VERTEX, buffer: { type: 'uniform' } }],
    });
    this.cameraBuffer = device.createBuffer({ label: 'camera', size: CAMERA.size, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST });
    this.cameraGroup = device.createBindGroup({ label: 'camera', layout: cameraLayout, entries: [{ binding: 0, resource: { buffer: this.cameraBuffer } }] });
    this.preprocess = new PreprocessPass(device, cameraLayout);
    this.draw = new SplatDrawPass(device, cameraLayout, this.format);
    this.countStaging = device.createBuffer({ label: 'visible count readback', size: 16, usage: GPUBufferUsage.MAP_READ | GPUBufferUsage.COPY_DST });
    this.timing = device.features.has('timestamp-query')
      ? {
          querySet: device.createQuerySet({ label: 'pass timestamps', type: 'timestamp', count: 6 }),
          resolve: device.createBuffer({ label: 'timestamps', size: 48, usage: GPUBufferUsage.QUERY_RESOLVE | GPUBufferUsage.COPY_SRC }),
          staging: device.createBuffer({ label: 'timestamps readback', size: 48, usage: GPUBufferUsage.MAP_READ | GPUBufferUsage.COPY_DST }),
          busy: false,
        }
      : null;
    this.resizeObserver = new ResizeObserver(() => this.resize());
    this.resizeObserver.observe(canvas);
    this.resize();
    this.rafId = requestAnimationFrame((t) => this.tick(t));
  }

  get cameraPose(): CameraPose {
    return { position: [...this.pose.position], yaw: this.pose.yaw, pitch: this.pose.pitch, fovY: this.pose.fovY };
  }

  setPose(pose: CameraPose): void {
    this.pose = { position: [...pose.position], yaw: pose.yaw, pitch: pose.pitch, fovY: pose.fovY };
    this.requestFrame();
  }

  setBackground(rgb: [number, number, number]): void {
    this.draw.setBackground(rgb);
    this.requestFrame();
  }

  /** Add or update model `index` (a layer or an object): model -> world matrix and visibility. */
  setModel(index: number, matrix: ArrayLike<number>, visible: boolean, fade = 1): void {
    this.store.setModel(index, matrix, visible, fade);
    this.requestFrame();
  }

  /** Model `index`'s opacity scale, 0..1 (a level-of-detail blend step). */
  setFade(index: number, fade: number): void {
    this.store.setFade(index, fade);
    this.requestFrame();
  }

  /** Every frame draws every shown model's Gaussians (no order to wait for, unlike WebGL2's worker sort). */
  drawsShown(): boolean {
    return true;
  }

  /** Make room ahead for `splats` more Gaussians and `shFloats` more SH floats. */
  reserve(splats: number, shFloats: number): void {
    this.store.reserve(splats, shFloats);
  }

  upload(splats: SplatUpload, model: number): SplatRange {
    const range = this.store.append(splats, model);
    this.stats.splatsLoaded = this.store.count;
    this.requestFrame();
    return range;
  }

  /** A file no longer shown (its model already hidden): its Gaussians are reclaimed before the next frame. */
  release(range: SplatRange): void {
    this.store.release(range);
    this.requestFrame();
  }

  requestFrame(): void {
    this.dirty = true;
  }

  /** Resolves after the next frame is drawn and finished on the GPU, with its visible count. */
  nextFrame(): Promise<FrameInfo> {
    this.requestFrame();
    return new Promise((resolve) => this.frameWaiters.push(resolve));
  }

  /** Draw a frame now and read the canvas back as RGBA bytes (tests and screenshots; never per frame). */
  async readPixels(): Promise<{ width: number; height: number; rgba: Uint8Array; splatsDrawn: number }> {
    const { width, height } = this.canvas;
    const bytesPerRow = Math.ceil((width * 4) / 256) * 256;
    const buffer = this.device.createBuffer({ label: 'canvas readback', size: bytesPerRow * height, usage: GPUBufferUsage.MAP_READ | GPUBufferUsage.COPY_DST });
    const info = this.render((encoder, texture) => {
      encoder.copyTextureToBuffer({ texture }, { buffer, bytesPerRow }, [width, height]);
    }, true);
    await buffer.mapAsync(GPUMapMode.READ);
    const src = new Uint8Array(buffer.getMappedRange());
    const rgba = new Uint8Array(width * height * 4);
    const bgra = this.format === 'bgra8unorm';
    for (let y = 0; y < height; y++) {
      for (let x = 0; x < width; x++) {
        const s = y * bytesPerRow + x * 4;
        const d = (y * width + x) * 4;
        rgba[d] = src[s + (bgra ? 2 : 0)];
        rgba[d + 1] = src[s + 1];
        rgba[d + 2] = src[s + (bgra ? 0 : 2)];
        rgba[d + 3] = src[s + 3];
      }
    }
    buffer.destroy();
    return { width, height, rgba, splatsDrawn: (await info).splatsDrawn };
  }

  /** Draw a frame and read back its Projected structs (tests: the GPU projection against the CPU reference). */
  async readProjected(): Promise<{ count: number; bytes: ArrayBuffer }> {
    const projected = () => this.preprocess.projected!;
    const size = Math.max(16, this.store.count * PROJECTED.size);
    const buffer = this.device.createBuffer({ label: 'projected readback', size, usage: GPUBufferUsage.MAP_READ | GPUBufferUsage.COPY_DST });
    const info = await this.render((encoder) => encoder.copyBufferToBuffer(projected(), 0, buffer, 0, size), true);
    await buffer.mapAsync(GPUMapMode.READ);
    const bytes = buffer.getMappedRange().slice(0, info.splatsDrawn * PROJECTED.size);
    buffer.destroy();
    return { count: info.splatsDrawn, bytes };
  }

  destroy(): void {
    this.destroyed = true;
    cancelAnimationFrame(this.rafId);
    this.resizeObserver.disconnect();
    this.store.destroy();
    this.sort?.destroy();
    this.preprocess.destroy();
    this.draw.destroy();
    this.cameraBuffer.destroy();
    this.countStaging.destroy();
    this.timing?.querySet.destroy();
    this.context.unconfigure();
    this.device.destroy();
  }

  private resize(): void {
    const dpr = window.devicePixelRatio || 1;
    const width = Math.max(1, Math.round(this.canvas.clientWidth * dpr));
    const height = Math.max(1, Math.round(this.canvas.clientHeight * dpr));
    const max = this.device.limits.maxTextureDimension2D;
    if (width !== this.canvas.width || height !== this.canvas.height) {
      this.canvas.width = Math.min(width, max);
      this.canvas.height = Math.min(height, max);
      this.requestFrame();
    }
  }

  private tick(now: number): void {
    if (this.destroyed) return;
    this.rafId = requestAnimationFrame((t) => this.tick(t));
    const dt = this.lastTick ? Math.min(0.25, (now - this.lastTick) / 1000) : 0;
    this.lastTick = now;
    this.resize();
    if (this.onTick?.(dt)) this.dirty = true;
    this.countFps(now);
    if (!this.dirty) return;
    this.dirty = false;
    const waiters = this.frameWaiters.splice(0);
    void this.render(undefined, waiters.length > 0).then((info) => {
      for (const waiter of waiters) waiter(info);
    });
  }

  /** Ensure the sort / output buffers match the store's capacity and the scene bind group its buffers. */
  private bindBuffers(): GpuRadixSort {
    if (!this.sort || this.sort.capacity < this.store.capacity) {
      this.sort?.destroy();
      this.sort = new GpuRadixSort(this.device, this.store.capacity, this.preprocess.visibleCount);
      this.preprocess.bindOutputs(this.store.capacity, this.sort.keys, this.sort.values);
      this.draw.bindSplats(this.preprocess.projected!, this.sort.values);
    }
    if (this.sceneGeneration !== this.store.generation || !this.sceneGroup) {
      this.sceneGroup = this.device.createBindGroup({
        label: 'scene',
        layout: this.preprocess.layouts.scene,
        entries: [
          { binding: 0, resource: { buffer: this.store.splats } },
          { binding: 1, resource: { buffer: this.store.sh } },
          { binding: 2, resource: { buffer: this.store.models } },
        ],
      });
      this.sceneGeneration = this.store.generation;
    }
    return this.sort;
  }

  private render(extra?: (encoder: GPUCommandEncoder, canvasTexture: GPUTexture) => void, needCount = false): Promise<FrameInfo> {
    this.onBeforeDraw?.(performance.now());
    if (this.store.releasedSplats > 0) {
      this.store.compact(); // released files' Gaussians out, before this frame binds the buffers
      this.stats.splatsLoaded = this.store.count;
    }
    const sort = this.bindBuffers();
    const { width, height } = this.canvas;
    this.device.queue.writeBuffer(this.cameraBuffer, 0, packCamera({
      view: viewMatrix(this.pose),
      position: this.pose.position,
      focal: focalPixels(this.pose.fovY, height),
      viewport: [width, height],
      near: NEAR,
      splatCount: this.store.count,
    }, this.cameraBytes));
    const texture = this.context.getCurrentTexture();
    const encoder = this.device.createCommandEncoder({ label: 'frame' });
    const timing = this.timing && !this.timing.busy ? this.timing : null;
    this.preprocess.encode(encoder, this.cameraGroup, this.sceneGroup!, this.store.count,
      timing ? { querySet: timing.querySet, beginningOfPassWriteIndex: 0, endOfPassWriteIndex: 1 } : undefined);
    sort.encode(encoder, timing ? { querySet: timing.querySet, beginningOfPassWriteIndex: 2, endOfPassWriteIndex: 3 } : undefined);
    this.draw.encode(encoder, this.cameraGroup, this.preprocess.drawArgs, texture,
      timing ? { querySet: timing.querySet, beginningOfPassWriteIndex: 4, endOfPassWriteIndex: 5 } : undefined);
    extra?.(encoder, texture);
    // the visible count is read back only when someone waits for this frame or the stats are stale, and never waited on here
    const now = performance.now();
    const wantCount = needCount || (!this.countBusy && now - this.lastCountRead > 250);
    // a waiter must get this frame's count: if the shared staging buffer is still mapping, use a fresh one
    const staging = this.countBusy && wantCount
      ? this.device.createBuffer({ label: 'visible count readback (extra)', size: 16, usage: GPUBufferUsage.MAP_READ | GPUBufferUsage.COPY_DST })
      : this.countStaging;
    if (wantCount) encoder.copyBufferToBuffer(this.preprocess.visibleCount, 0, staging, 0, 16);
    if (timing) {
      encoder.resolveQuerySet(timing.querySet, 0, 6, timing.resolve, 0);
      encoder.copyBufferToBuffer(timing.resolve, 0, timing.staging, 0, 48);
    }
    this.device.queue.submit([encoder.finish()]);
    this.frameTimes.push(now);
    this.countFps(now);
    if (timing) void this.readTimings(timing);
    const info = { splatsDrawn: this.stats.splatsDrawn, width, height };
    if (!wantCount) {
      return this.device.queue.onSubmittedWorkDone().then(() => info);
    }
    const shared = staging === this.countStaging;
    if (shared) this.countBusy = true;
    this.lastCountRead = now;
    return staging.mapAsync(GPUMapMode.READ).then(() => {
      info.splatsDrawn = new Uint32Array(staging.getMappedRange())[0];
      if (shared) {
        staging.unmap();
        this.countBusy = false;
      } else staging.destroy();
      this.stats.splatsDrawn = info.splatsDrawn;
      this.onFrame?.(this.stats);
      return info;
    });
  }

  /** frames drawn in the last second (0 while the view stands still: frames are drawn on demand) */
  private countFps(now: number): void {
    while (this.frameTimes.length && this.frameTimes[0] < now - 1000) this.frameTimes.shift();
    this.stats.fps = this.frameTimes.length;
  }

  private async readTimings(timing: Timing): Promise<void> {
    timing.busy = true;
    await timing.staging.mapAsync(GPUMapMode.READ);
    const t = new BigInt64Array(timing.staging.getMappedRange().slice(0));
    timing.staging.unmap();
    timing.busy = false;
    const ms = (a: number, b: number) => Number(t[b] - t[a]) / 1e6;
    this.stats.preprocessMs = ms(0, 1);
    this.stats.sortMs = ms(2, 3);
    this.stats.drawMs = ms(4, 5);
    this.stats.frameMs = ms(0, 5);
  }
}
