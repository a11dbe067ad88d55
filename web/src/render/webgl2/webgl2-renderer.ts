/**
 * The WebGL2 splat renderer: the WebGPU renderer's interface and maths on WebGL2, for browsers without
 * WebGPU and for WebXR (an XRWebGLLayer is what headsets ship). Gaussians live in float / integer
 * textures (gl-splat-store.ts: the Splat struct of gpu-layout.ts, 4 RGBA32UI texels each; SH floats in
 * RGBA32F; models in RGBA32F), a sort worker returns the back-to-front order for a view (sort-client.ts),
 * keeping only what the vertex shader would draw in the views it covers (the canvas, or both eyes; the
 * page never sorts; a frame may draw with the previous view's order while the next is computed), and one
 * instanced draw of 4-vertex strips projects every Gaussian in its vertex shader (splat.vert, built by
 * gl-program.ts) and blends premultiplied alpha into a 16-bit float target (accumulation-target.ts),
 * composited over the background (composite.frag). Without float render targets it blends straight onto
 * the background (8-bit accumulation; a little less exact). This file owns the frame loop and the draw.
 * Call destroy().
 */
import type { CameraPose } from '../../camera/camera';
import type { SplatData } from '../../format/splats';
import { applyToRanges, planCompaction, type LiveRange } from '../compaction';
import type { FrameInfo, RenderStats } from '../renderer';
import { NEAR } from '../renderer';
import { AccumulationTarget } from './accumulation-target';
import type { KeyBits } from './depth-sort';
import { createPrograms, type GlPrograms } from './gl-program';
import { bindTexture, GlSplatStore } from './gl-splat-store';
import { viewFromPose, type GlView } from './gl-view';
import { SortClient, type OrderReply, type SortRequestViews } from './sort-client';
import { DEFAULT_SPLAT_BUDGET } from './splat-budget';

export type { SortRequestViews } from './sort-client';

export class WebGl2UnavailableError extends Error {
  override readonly name = 'WebGl2UnavailableError';
}

export interface WebGl2Options {
  /** the splat budget (splat-budget.ts) */
  budget?: number;
  keyBits?: KeyBits;
}

export interface WebGl2Stats extends RenderStats {
  /** Gaussians the splat budget keeps (= splatsLoaded when under budget) */
  splatsKept: number;
  /** the sort worker's time for the last order, ms (CPU, off the page's thread) */
  workerSortMs: number | null;
}

export class WebGl2Renderer {
  readonly kind = 'webgl2' as const;
  /** resolves with a message if the WebGL2 context is lost */
  readonly lost: Promise<string>;
  private lostNow: (message: string) => void = () => {};
  readonly stats: WebGl2Stats = { fps: 0, splatsDrawn: 0, splatsLoaded: 0, preprocessMs: null, sortMs: null, drawMs: null, frameMs: null, splatsKept: 0, workerSortMs: null };
  onTick: ((dt: number) => boolean) | null = null;
  onFrame: ((stats: RenderStats) => void) | null = null;
  onError: ((message: string) => void) | null = null;
  /** called as each frame (desktop or XR) starts drawing (level-of-detail blends step here) */
  onBeforeDraw: ((now: number) => void) | null = null;
  /** false while an XR session draws (its own frame loop); the window loop then idles */
  windowLoop = true;
  readonly gl: WebGL2RenderingContext;
  readonly floatTarget: boolean;
  private pose: CameraPose = { position: [0, 0, 0], yaw: 0, pitch: 0, fovY: 60 };
  private background: [number, number, number] = [0, 0, 0];
  private readonly programs: GlPrograms;
  private readonly vao: WebGLVertexArrayObject;
  private readonly orderBuffer: WebGLBuffer;
  private readonly store: GlSplatStore;
  private readonly accumulation: AccumulationTarget;
  private modelsSent = false;
  // sorting
  private readonly sorter: SortClient;
  private orderCount = 0;
  /** the order on the GPU (kept to remap it when the store is compacted) */
  private order: Uint32Array | null = null;
  private readonly live = new Set<LiveRange>();
  private released = 0;
  // the window frame loop
  private dirty = true;
  private frameWaiters: ((info: FrameInfo) => void)[] = [];
  private rafId = 0;
  private lastTick = 0;
  private frameTimes: number[] = [];
  private readonly resizeObserver: ResizeObserver;
  private destroyed = false;
  private readonly pixel = new Uint8Array(4);

  static create(canvas: HTMLCanvasElement, options: WebGl2Options = {}): WebGl2Renderer {
    const gl = canvas.getContext('webgl2', { antialias: false, alpha: false, depth: false, stencil: false, premultipliedAlpha: true, preserveDrawingBuffer: false, xrCompatible: true, powerPreference: 'high-performance' } as WebGLContextAttributes) as WebGL2RenderingContext | null;
    if (!gl) throw new WebGl2UnavailableError('This browser offers neither WebGPU nor WebGL2, one of which the 3D viewer needs. Use a recent Chrome, Edge, Firefox or Safari.');
    return new WebGl2Renderer(canvas, gl, options);
  }

  private constructor(
    readonly canvas: HTMLCanvasElement,
    gl: WebGL2RenderingContext,
    options: WebGl2Options,
  ) {
    this.gl = gl;
    this.floatTarget = gl.getExtension('EXT_color_buffer_float') !== null;
    const maxTexture = gl.getParameter(gl.MAX_TEXTURE_SIZE) as number;
    this.programs = createPrograms(gl);
    this.vao = gl.createVertexArray()!;
    this.orderBuffer = gl.createBuffer()!;
    gl.bindVertexArray(this.vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.orderBuffer);
    gl.bufferData(gl.ARRAY_BUFFER, 4, gl.DYNAMIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribIPointer(0, 1, gl.UNSIGNED_INT, 0, 0);
    gl.vertexAttribDivisor(0, 1);
    gl.bindVertexArray(null);
    this.lost = new Promise((resolve) => (this.lostNow = resolve));
    canvas.addEventListener('webglcontextlost', (e) => {
      e.preventDefault();
      this.lostNow('the WebGL2 context was lost');
    });

    this.sorter = new SortClient({
      prepare: () => {
        if (this.released > 0) this.compact();
      },
      beforeSend: () => {
        if (this.modelsSent) return;
        this.sorter.post({ type: 'models', ...this.store.models() });
        this.modelsSent = true;
      },
      received: (reply) => this.onSorted(reply),
      error: (message) => this.onError?.(message),
    }, options.keyBits ?? 32);
    this.sorter.post({ type: 'budget', budget: options.budget ?? DEFAULT_SPLAT_BUDGET });
    this.store = new GlSplatStore(gl, Math.min(4096, maxTexture), maxTexture);
    this.accumulation = new AccumulationTarget(gl);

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
    this.background = [...rgb];
    this.requestFrame();
  }

  setBudget(budget: number): void {
    this.sorter.post({ type: 'budget', budget });
    this.sorter.generation++;
    this.requestFrame();
  }

  setModel(index: number, matrix: ArrayLike<number>, visible: boolean, fade = 1): void {
    this.store.setModel(index, matrix, visible, fade);
    this.modelsSent = false;
    this.sorter.generation++;
    this.requestFrame();
  }

  /** Model `index`'s opacity scale, 0..1 (a level-of-detail blend step: the order stays valid, no re-sort). */
  setFade(index: number, fade: number): void {
    this.store.setFade(index, fade);
    this.requestFrame();
  }

  /** true when the order drawn holds every shown model's Gaussians (false from a change of visibility until the worker's new order arrives) */
  drawsShown(): boolean {
    return this.sorter.isCurrent();
  }

  /** This renderer draws into an XRWebGLLayer (xr/xr-page.ts). */
  get xr(): WebGl2Renderer {
    return this;
  }

  /** Make room ahead for `splats` more Gaussians and `shFloats` more SH floats (one allocation, not one per file). */
  reserve(splats: number, shFloats: number): void {
    this.store.reserve(splats, shFloats);
  }

  upload(s: SplatData, model: number): { start: number; count: number } {
    if (model >= this.store.modelCount) throw new Error(`model ${model} was not set before its splats`);
    const range = this.store.append(s, model);
    this.live.add(range);
    if (s.count === 0) return range;
    this.stats.splatsLoaded = this.store.count;
    this.sorter.post({ type: 'splats', start: range.start, count: s.count, model, positions: s.positions.slice(), scales: s.scales.slice(), rotations: s.rotations.slice(), alphas: s.alphas.slice() });
    this.sorter.generation++;
    this.requestFrame();
    return range;
  }

  requestFrame(): void {
    this.dirty = true;
  }

  /** A file no longer shown (its model already hidden): its Gaussians are reclaimed before the next sort. */
  release(range: { start: number; count: number }): void {
    if (!this.live.delete(range as LiveRange)) return;
    this.released += range.count;
    this.requestFrame();
  }

  /**
   * Close the released ranges' holes (render/compaction.ts, on the CPU arrays): textures re-uploaded, the
   * worker told to move its copies the same way, the order on the GPU remapped so the next frame draws
   * the same Gaussians while the new sort runs; a sort in flight indexes the old layout and is dropped.
   */
  private compact(): void {
    const plan = planCompaction([...this.live]);
    const remap = new Int32Array(this.store.count).fill(-1);
    for (const m of plan.moves) for (let i = 0; i < m.count; i++) remap[m.src + i] = m.dst + i;
    this.store.compact(plan);
    applyToRanges([...this.live], plan);
    this.sorter.post({ type: 'compact', moves: Uint32Array.from(plan.moves.flatMap((m) => [m.src, m.dst, m.count])), count: plan.count });
    if (this.order) {
      const order = new Uint32Array(this.orderCount);
      let n = 0;
      for (let k = 0; k < this.orderCount; k++) {
        const j = remap[this.order[k]];
        if (j >= 0) order[n++] = j;
      }
      this.uploadOrder(order, n);
    }
    this.sorter.drop();
    this.released = 0;
    this.stats.splatsLoaded = this.store.count;
    this.sorter.generation++;
  }

  private uploadOrder(order: Uint32Array, count: number): void {
    const gl = this.gl;
    gl.bindBuffer(gl.ARRAY_BUFFER, this.orderBuffer);
    gl.bufferData(gl.ARRAY_BUFFER, order.subarray(0, Math.max(1, count)), gl.DYNAMIC_DRAW);
    gl.bindBuffer(gl.ARRAY_BUFFER, null);
    this.order = order;
    this.orderCount = count;
  }

  /** Resolves after the next frame drawn with the order sorted for its own view, finished on the GPU. */
  nextFrame(): Promise<FrameInfo> {
    this.requestFrame();
    return new Promise((resolve) => this.frameWaiters.push(resolve));
  }

  /** Draw the desktop view now (with a fresh order) and read the canvas back as RGBA, top row first. */
  async readPixels(): Promise<{ width: number; height: number; rgba: Uint8Array; splatsDrawn: number }> {
    this.resize();
    await this.whenSorted(() => this.desktopViews());
    const view = this.desktopView();
    this.drawViews([view], null, view.width, view.height);
    return { ...this.readFramebuffer(0, 0, view.width, view.height), splatsDrawn: this.orderCount };
  }

  /** Read `width` x `height` pixels at (x, y) (bottom-left origin) of the bound draw framebuffer, top row first. */
  readFramebuffer(x: number, y: number, width: number, height: number): { width: number; height: number; rgba: Uint8Array } {
    const gl = this.gl;
    const raw = new Uint8Array(width * height * 4);
    gl.readPixels(x, y, width, height, gl.RGBA, gl.UNSIGNED_BYTE, raw);
    const rgba = new Uint8Array(raw.length);
    const row = width * 4;
    for (let r = 0; r < height; r++) rgba.set(raw.subarray((height - 1 - r) * row, (height - r) * row), r * row);
    return { width, height, rgba };
  }

  /** Ask the worker to sort for `views` unless that order is there or on its way. */
  sortFor(views: SortRequestViews): void {
    this.sorter.request(views);
  }

  /** true when the uploaded order was sorted for `views` and the current splats / models */
  isSorted(views: SortRequestViews): boolean {
    return this.sorter.isSorted(views);
  }

  /** Resolves once the order for `views()` (re-read as it changes) has arrived. */
  whenSorted(views: () => SortRequestViews): Promise<void> {
    return this.sorter.whenSorted(views);
  }

  /**
   * Draw `views` into `framebuffer` (null: the canvas) of the given size with the current order: the
   * desktop view, or an XR frame's eyes (one order shared by both). Returns the instances drawn.
   */
  drawViews(views: GlView[], framebuffer: WebGLFramebuffer | null, fbWidth: number, fbHeight: number): number {
    const gl = this.gl;
    this.onBeforeDraw?.(performance.now());
    this.store.flush();
    const target = this.floatTarget ? this.accumulation.sized(fbWidth, fbHeight) : null;
    gl.bindFramebuffer(gl.FRAMEBUFFER, target ? target.framebuffer : framebuffer);
    gl.disable(gl.DEPTH_TEST);
    gl.disable(gl.CULL_FACE);
    gl.enable(gl.SCISSOR_TEST);
    const clear = target ? [0, 0, 0, 0] : [...this.background, 1];
    for (const v of views) {
      gl.viewport(v.x, v.y, v.width, v.height);
      gl.scissor(v.x, v.y, v.width, v.height);
      gl.clearColor(clear[0], clear[1], clear[2], clear[3]);
      gl.clear(gl.COLOR_BUFFER_BIT);
    }
    gl.enable(gl.BLEND);
    gl.blendEquation(gl.FUNC_ADD);
    gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
    gl.useProgram(this.programs.splat);
    const u = this.programs.uniforms;
    this.store.bind(u.u_splats, u.u_sh, u.u_models);
    gl.bindVertexArray(this.vao);
    for (const v of views) {
      gl.viewport(v.x, v.y, v.width, v.height);
      gl.scissor(v.x, v.y, v.width, v.height);
      gl.uniformMatrix4fv(u.u_view, false, v.view);
      gl.uniform3f(u.u_cam_pos, v.position[0], v.position[1], v.position[2]);
      gl.uniform2f(u.u_focal, v.fx, v.fy);
      gl.uniform2f(u.u_principal, v.cx, v.cy);
      gl.uniform2f(u.u_viewport, v.width, v.height);
      gl.uniform1f(u.u_near, NEAR);
      gl.uniform4f(u.u_target, v.x, v.y, v.width, v.height);
      if (this.orderCount > 0) gl.drawArraysInstanced(gl.TRIANGLE_STRIP, 0, 4, this.orderCount);
    }
    gl.bindVertexArray(null);
    gl.disable(gl.BLEND);
    if (target) {
      gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
      gl.disable(gl.SCISSOR_TEST);
      gl.viewport(0, 0, fbWidth, fbHeight);
      gl.useProgram(this.programs.composite);
      bindTexture(gl, 0, target, this.programs.compositeUniforms.u_accumulated);
      gl.uniform3f(this.programs.compositeUniforms.u_background, this.background[0], this.background[1], this.background[2]);
      gl.drawArrays(gl.TRIANGLES, 0, 3);
    }
    gl.disable(gl.SCISSOR_TEST);
    const now = performance.now();
    this.frameTimes.push(now);
    this.countFps(now);
    this.stats.splatsDrawn = this.orderCount;
    return this.orderCount;
  }

  /** The desktop view of the canvas at the current pose. */
  desktopView(): GlView {
    return viewFromPose(this.pose, this.canvas.width, this.canvas.height);
  }

  private desktopViews(): SortRequestViews {
    const v = this.desktopView();
    return { sort: v.view, cull: [v] };
  }

  destroy(): void {
    this.destroyed = true;
    cancelAnimationFrame(this.rafId);
    this.resizeObserver.disconnect();
    this.sorter.destroy();
    const gl = this.gl;
    this.store.destroy();
    this.accumulation.destroy();
    gl.deleteBuffer(this.orderBuffer);
    gl.deleteVertexArray(this.vao);
    gl.deleteProgram(this.programs.splat);
    gl.deleteProgram(this.programs.composite);
  }

  private onSorted(reply: OrderReply): void {
    this.uploadOrder(reply.order, reply.count);
    this.stats.workerSortMs = reply.sortMs;
    this.stats.sortMs = reply.sortMs;
    this.stats.splatsKept = reply.kept;
    this.dirty = true;
  }

  private resize(): void {
    if (!this.windowLoop) return; // an XR session owns the canvas size
    const dpr = window.devicePixelRatio || 1;
    const max = this.gl.getParameter(this.gl.MAX_RENDERBUFFER_SIZE) as number;
    const width = Math.min(max, Math.max(1, Math.round(this.canvas.clientWidth * dpr)));
    const height = Math.min(max, Math.max(1, Math.round(this.canvas.clientHeight * dpr)));
    if (width !== this.canvas.width || height !== this.canvas.height) {
      this.canvas.width = width;
      this.canvas.height = height;
      this.requestFrame();
    }
  }

  private tick(now: number): void {
    if (this.destroyed) return;
    this.rafId = requestAnimationFrame((t) => this.tick(t));
    const dt = this.lastTick ? Math.min(0.25, (now - this.lastTick) / 1000) : 0;
    this.lastTick = now;
    this.countFps(now);
    if (!this.windowLoop) return;
    this.resize();
    if (this.onTick?.(dt)) this.dirty = true;
    if (!this.dirty) return;
    this.dirty = false;
    const view = this.desktopView();
    const views = { sort: view.view, cull: [view] };
    this.sortFor(views);
    this.drawViews([view], null, view.width, view.height);
    if (this.isSorted(views)) {
      const info = { splatsDrawn: this.orderCount, width: view.width, height: view.height };
      // like the WebGPU renderer's, a waited-for frame resolves once the GPU has finished it (a 1-pixel read waits)
      if (this.frameWaiters.length) this.gl.readPixels(0, 0, 1, 1, this.gl.RGBA, this.gl.UNSIGNED_BYTE, this.pixel);
      for (const waiter of this.frameWaiters.splice(0)) waiter(info);
      this.onFrame?.(this.stats);
    }
  }

  private countFps(now: number): void {
    while (this.frameTimes.length && this.frameTimes[0] < now - 1000) this.frameTimes.shift();
    this.stats.fps = this.frameTimes.length;
  }
}
