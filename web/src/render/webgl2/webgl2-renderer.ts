/**
 * The WebGL2 splat renderer: the WebGPU renderer's interface and maths on WebGL2, for browsers without
 * WebGPU and for WebXR (an XRWebGLLayer is what headsets ship). Gaussians live in float / integer
 * textures (the Splat struct of gpu-layout.ts, 4 RGBA32UI texels each; SH floats in RGBA32F; models in
 * RGBA32F), a sort worker returns the back-to-front order for a view, keeping only what the vertex shader
 * would draw in the views it covers (the canvas, or both eyes; the page never sorts; a frame may
 * draw with the previous view's order while the next is computed), and one instanced draw of 4-vertex
 * strips projects every Gaussian in its vertex shader (splat.vert) and blends premultiplied alpha into a
 * 16-bit float target, composited over the background (composite.frag). Without float render targets it
 * blends straight onto the background (8-bit accumulation; a little less exact). Call destroy().
 */
import type { CameraPose } from '../../camera/camera';
import type { SplatData } from '../../format/splats';
import { applyToRanges, compactArrays, planCompaction, type LiveRange } from '../compaction';
import { ANTIALIASED_BIT, MODEL_INDEX_BITS, NO_SH, SH_DEGREE_SHIFT, SPLAT, packSplats } from '../gpu-layout';
import { REFERENCE } from '../preprocess/preprocess';
import type { FrameInfo, RenderStats } from '../renderer';
import { NEAR } from '../renderer';
import type { KeyBits } from './depth-sort';
import compositeFrag from './composite.frag?raw';
import compositeVert from './composite.vert?raw';
import { sameMatrix, viewFromPose, type GlView } from './gl-view';
import splatFrag from './splat.frag?raw';
import splatVert from './splat.vert?raw';
import type { SortReply, SortRequest } from './sort-protocol';
import { DEFAULT_SPLAT_BUDGET } from './splat-budget';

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

const SPLAT_TEXELS = SPLAT.size / 16; // RGBA32UI texels per Gaussian
const MODEL_TEXELS = 5;
const GROW = 1.5;

interface DataTexture {
  texture: WebGLTexture;
  width: number;
  height: number;
}

interface SortState {
  id: number;
  /** the sort view and the culling views' matrices and intrinsics, flattened (what the order is for) */
  key: Float64Array;
  generation: number;
}

/** The sort view (depth order) and the views the order must cover (the canvas, or both eyes). */
export interface SortRequestViews {
  sort: Float32Array;
  cull: GlView[];
}

function sortKey(v: SortRequestViews): Float64Array {
  const out = new Float64Array(16 + v.cull.length * 22);
  out.set(v.sort, 0);
  v.cull.forEach((c, k) => {
    out.set(c.view, 16 + k * 22);
    out.set([c.fx, c.fy, c.cx, c.cy, c.width, c.height], 32 + k * 22);
  });
  return out;
}

export class WebGl2Renderer {
  readonly kind = 'webgl2' as const;
  readonly stats: WebGl2Stats = { fps: 0, splatsDrawn: 0, splatsLoaded: 0, preprocessMs: null, sortMs: null, drawMs: null, frameMs: null, splatsKept: 0, workerSortMs: null };
  onTick: ((dt: number) => boolean) | null = null;
  onFrame: ((stats: RenderStats) => void) | null = null;
  onError: ((message: string) => void) | null = null;
  /** false while an XR session draws (its own frame loop); the window loop then idles */
  windowLoop = true;
  readonly gl: WebGL2RenderingContext;
  readonly floatTarget: boolean;
  private pose: CameraPose = { position: [0, 0, 0], yaw: 0, pitch: 0, fovY: 60 };
  private background: [number, number, number] = [0, 0, 0];
  private readonly splatProgram: WebGLProgram;
  private readonly compositeProgram: WebGLProgram;
  private readonly uniforms: Record<string, WebGLUniformLocation | null>;
  private readonly compositeUniforms: Record<string, WebGLUniformLocation | null>;
  private readonly vao: WebGLVertexArrayObject;
  private readonly orderBuffer: WebGLBuffer;
  private readonly maxTexture: number;
  private readonly texWidth: number;
  // CPU copies (the textures are rebuilt from them when they grow)
  private splatWords = new Uint32Array(0);
  private shFloats = new Float32Array(0);
  private modelData = new Float32Array(0);
  private splatTex: DataTexture | null = null;
  private shTex: DataTexture | null = null;
  private modelTex: DataTexture | null = null;
  private count = 0;
  private shCount = 0;
  private modelCount = 0;
  private splatsDirty: [number, number] | null = null;
  private shDirty: [number, number] | null = null;
  private modelsDirty = true;
  private modelsSent = false;
  private accumulation: { texture: WebGLTexture; framebuffer: WebGLFramebuffer; width: number; height: number } | null = null;
  // sorting
  private readonly worker: Worker;
  private readonly keyBits: KeyBits;
  private generation = 0;
  private sortSeq = 0;
  private inFlight: SortState | null = null;
  private sorted: SortState | null = null;
  private orderCount = 0;
  /** the order on the GPU (kept to remap it when the store is compacted) */
  private order: Uint32Array | null = null;
  private readonly live = new Set<LiveRange>();
  private released = 0;
  private sortTarget: SortRequestViews | null = null;
  private freshWaiters: { views: () => SortRequestViews; resolve: () => void }[] = [];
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
    this.keyBits = options.keyBits ?? 32;
    this.floatTarget = gl.getExtension('EXT_color_buffer_float') !== null;
    this.maxTexture = gl.getParameter(gl.MAX_TEXTURE_SIZE) as number;
    this.texWidth = Math.min(4096, this.maxTexture);
    const defines = [
      `#define LOW_PASS ${glsl(REFERENCE.LOW_PASS)}`, `#define ALPHA_MIN ${glsl(REFERENCE.ALPHA_MIN)}`, `#define ALPHA_MAX ${glsl(REFERENCE.ALPHA_MAX)}`,
      `#define SMALL_RADIUS ${glsl(REFERENCE.SMALL_RADIUS)}`, `#define MAX_RADIUS ${glsl(REFERENCE.MAX_RADIUS)}`, `#define FRUSTUM_CLAMP ${glsl(REFERENCE.FRUSTUM_CLAMP)}`,
      `#define MODEL_INDEX_BITS ${MODEL_INDEX_BITS}u`, `#define SH_DEGREE_SHIFT ${SH_DEGREE_SHIFT}u`, `#define ANTIALIASED_BIT ${ANTIALIASED_BIT}u`, `#define NO_SH ${NO_SH}u`,
    ].join('\n');
    this.splatProgram = program(gl, 'splat', withDefines(splatVert, defines), withDefines(splatFrag, defines));
    this.compositeProgram = program(gl, 'composite', compositeVert, compositeFrag);
    const loc = (p: WebGLProgram, names: string[]) => Object.fromEntries(names.map((n) => [n, gl.getUniformLocation(p, n)]));
    this.uniforms = loc(this.splatProgram, ['u_splats', 'u_sh', 'u_models', 'u_view', 'u_cam_pos', 'u_focal', 'u_principal', 'u_viewport', 'u_near', 'u_target']);
    this.compositeUniforms = loc(this.compositeProgram, ['u_accumulated', 'u_background']);
    this.vao = gl.createVertexArray()!;
    this.orderBuffer = gl.createBuffer()!;
    gl.bindVertexArray(this.vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.orderBuffer);
    gl.bufferData(gl.ARRAY_BUFFER, 4, gl.DYNAMIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribIPointer(0, 1, gl.UNSIGNED_INT, 0, 0);
    gl.vertexAttribDivisor(0, 1);
    gl.bindVertexArray(null);
    canvas.addEventListener('webglcontextlost', (e) => {
      e.preventDefault();
      this.onError?.('the WebGL2 context was lost');
    });

    this.worker = new Worker(new URL('./sort-worker.ts', import.meta.url), { type: 'module', name: 'splat-sort' });
    this.worker.onmessage = (event: MessageEvent<SortReply>) => this.onSorted(event.data);
    this.worker.onerror = (event) => this.onError?.(`the sort worker failed: ${event.message}`);
    this.post({ type: 'budget', budget: options.budget ?? DEFAULT_SPLAT_BUDGET });
    this.reserve(1024, 4);
    this.ensureModels(16);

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
    this.post({ type: 'budget', budget });
    this.generation++;
    this.requestFrame();
  }

  setModel(index: number, matrix: ArrayLike<number>, visible: boolean): void {
    this.ensureModels(index + 1);
    this.modelData.set(Array.from(matrix), index * MODEL_TEXELS * 4);
    this.modelData[index * MODEL_TEXELS * 4 + 16] = visible ? 1 : 0;
    this.modelCount = Math.max(this.modelCount, index + 1);
    this.modelsDirty = true;
    this.modelsSent = false;
    this.generation++;
    this.requestFrame();
  }

  /** Make room ahead for `splats` more Gaussians and `shFloats` more SH floats (one allocation, not one per file). */
  reserve(splats: number, shFloats: number): void {
    const needSplats = this.count + splats;
    if (needSplats * SPLAT_TEXELS * 4 > this.splatWords.length) {
      const cap = Math.max(needSplats, Math.ceil((this.splatWords.length / (SPLAT_TEXELS * 4)) * GROW));
      const next = new Uint32Array(roundRows(cap * SPLAT_TEXELS, this.texWidth) * 4);
      next.set(this.splatWords.subarray(0, this.count * SPLAT_TEXELS * 4));
      this.splatWords = next;
      this.splatTex = this.dataTexture(this.splatTex, next, 'RGBA32UI');
      this.splatsDirty = null; // the new texture holds everything uploaded so far
    }
    const needSh = this.shCount + shFloats;
    if (needSh > this.shFloats.length) {
      const cap = Math.max(needSh, Math.ceil(this.shFloats.length * GROW));
      const next = new Float32Array(roundRows(Math.ceil(cap / 4), this.texWidth) * 4);
      next.set(this.shFloats.subarray(0, this.shCount));
      this.shFloats = next;
      this.shTex = this.dataTexture(this.shTex, next, 'RGBA32F');
      this.shDirty = null;
    }
  }

  upload(s: SplatData, model: number): { start: number; count: number } {
    if (model >= this.modelCount) throw new Error(`model ${model} was not set before its splats`);
    this.reserve(s.count, s.sh.length);
    const range: LiveRange = { start: this.count, count: s.count, shStart: this.shCount, shLength: s.sh.length };
    this.live.add(range);
    if (s.count === 0) return range;
    const words = new Uint32Array(this.splatWords.buffer, range.start * SPLAT.size, s.count * (SPLAT.size / 4));
    words.set(new Uint32Array(packSplats(s, model, this.shCount)));
    this.shFloats.set(s.sh, this.shCount);
    this.splatsDirty = span(this.splatsDirty, range.start * SPLAT_TEXELS, (range.start + s.count) * SPLAT_TEXELS);
    if (s.sh.length) this.shDirty = span(this.shDirty, Math.floor(this.shCount / 4), Math.ceil((this.shCount + s.sh.length) / 4));
    this.shCount += s.sh.length;
    this.count += s.count;
    this.stats.splatsLoaded = this.count;
    this.post({ type: 'splats', start: range.start, count: s.count, model, positions: s.positions.slice(), scales: s.scales.slice(), rotations: s.rotations.slice(), alphas: s.alphas.slice() });
    this.generation++;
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
    const remap = new Int32Array(this.count).fill(-1);
    for (const m of plan.moves) for (let i = 0; i < m.count; i++) remap[m.src + i] = m.dst + i;
    compactArrays(this.splatWords, this.shFloats, plan);
    applyToRanges([...this.live], plan);
    this.count = plan.count;
    this.shCount = plan.shFloats;
    this.splatsDirty = this.count ? [0, this.count * SPLAT_TEXELS] : null;
    this.shDirty = this.shCount ? [0, Math.ceil(this.shCount / 4)] : null;
    this.post({ type: 'compact', moves: Uint32Array.from(plan.moves.flatMap((m) => [m.src, m.dst, m.count])), count: plan.count });
    if (this.order) {
      const order = new Uint32Array(this.orderCount);
      let n = 0;
      for (let k = 0; k < this.orderCount; k++) {
        const j = remap[this.order[k]];
        if (j >= 0) order[n++] = j;
      }
      this.uploadOrder(order, n);
    }
    this.inFlight = null;
    this.released = 0;
    this.stats.splatsLoaded = this.count;
    this.generation++;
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
    if (this.released > 0) this.compact();
    this.sortTarget = views;
    if (this.inFlight || this.isSorted(views)) return;
    if (!this.modelsSent) {
      this.post({ type: 'models', matrices: this.modelData.slice(0, this.modelCount * MODEL_TEXELS * 4).filter((_, i) => i % (MODEL_TEXELS * 4) < 16), visible: Uint8Array.from({ length: this.modelCount }, (_, m) => this.modelData[m * MODEL_TEXELS * 4 + 16]) });
      this.modelsSent = true;
    }
    this.inFlight = { id: ++this.sortSeq, key: sortKey(views), generation: this.generation };
    const frusta = views.cull.map((c) => ({ view: Float32Array.from(c.view), fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy, width: c.width, height: c.height }));
    this.post({ type: 'view', id: this.inFlight.id, view: Float32Array.from(views.sort), near: NEAR, keyBits: this.keyBits, frusta });
  }

  /** true when the uploaded order was sorted for `views` and the current splats / models */
  isSorted(views: SortRequestViews): boolean {
    return this.sorted !== null && this.sorted.generation === this.generation && sameMatrix(this.sorted.key, sortKey(views));
  }

  /** Resolves once the order for `views()` (re-read as it changes) has arrived. */
  whenSorted(views: () => SortRequestViews): Promise<void> {
    if (this.isSorted(views())) return Promise.resolve();
    this.sortFor(views());
    return new Promise((resolve) => this.freshWaiters.push({ views, resolve }));
  }

  /**
   * Draw `views` into `framebuffer` (null: the canvas) of the given size with the current order: the
   * desktop view, or an XR frame's eyes (one order shared by both). Returns the instances drawn.
   */
  drawViews(views: GlView[], framebuffer: WebGLFramebuffer | null, fbWidth: number, fbHeight: number): number {
    const gl = this.gl;
    this.flushTextures();
    const target = this.floatTarget ? this.accumulationFor(fbWidth, fbHeight) : null;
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
    gl.useProgram(this.splatProgram);
    const u = this.uniforms;
    this.bindTexture(0, this.splatTex!, u.u_splats);
    this.bindTexture(1, this.shTex!, u.u_sh);
    this.bindTexture(2, this.modelTex!, u.u_models);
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
      gl.useProgram(this.compositeProgram);
      this.bindTexture(0, target, this.compositeUniforms.u_accumulated);
      gl.uniform3f(this.compositeUniforms.u_background, this.background[0], this.background[1], this.background[2]);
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
    this.worker.terminate();
    const gl = this.gl;
    for (const t of [this.splatTex, this.shTex, this.modelTex, this.accumulation]) if (t) gl.deleteTexture(t.texture);
    if (this.accumulation) gl.deleteFramebuffer(this.accumulation.framebuffer);
    gl.deleteBuffer(this.orderBuffer);
    gl.deleteVertexArray(this.vao);
    gl.deleteProgram(this.splatProgram);
    gl.deleteProgram(this.compositeProgram);
  }

  private post(message: SortRequest): void {
    const transfer = message.type === 'splats' ? [message.positions.buffer, message.scales.buffer, message.rotations.buffer, message.alphas.buffer] : [];
    this.worker.postMessage(message, transfer as Transferable[]);
  }

  private onSorted(reply: SortReply): void {
    if (reply.type === 'error') {
      this.onError?.(`the sort worker failed: ${reply.message}`);
      return;
    }
    if (!this.inFlight || reply.id !== this.inFlight.id) return;
    this.uploadOrder(reply.order, reply.count);
    this.sorted = this.inFlight;
    this.inFlight = null;
    this.stats.workerSortMs = reply.sortMs;
    this.stats.sortMs = reply.sortMs;
    this.stats.splatsKept = reply.kept;
    this.dirty = true;
    for (const w of this.freshWaiters.splice(0)) {
      if (this.isSorted(w.views())) w.resolve();
      else this.freshWaiters.push(w);
    }
    // the view moved on while this order was computed: sort again for the newest
    const next = this.freshWaiters[0]?.views() ?? this.sortTarget;
    if (next && !this.isSorted(next)) this.sortFor(next);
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

  private ensureModels(n: number): void {
    const have = this.modelData.length / (MODEL_TEXELS * 4);
    if (n <= have) return;
    const cap = Math.max(n, have * 2);
    const next = new Float32Array(roundRows(cap * MODEL_TEXELS, this.texWidth) * 4);
    next.set(this.modelData);
    this.modelData = next;
    this.modelTex = this.dataTexture(this.modelTex, next, 'RGBA32F');
  }

  private flushTextures(): void {
    const gl = this.gl;
    const upload = (t: DataTexture, data: Uint32Array | Float32Array, dirty: [number, number], integer: boolean) => {
      const row0 = Math.floor(dirty[0] / t.width);
      const row1 = Math.ceil(dirty[1] / t.width);
      gl.bindTexture(gl.TEXTURE_2D, t.texture);
      gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, row0, t.width, row1 - row0, integer ? gl.RGBA_INTEGER : gl.RGBA, integer ? gl.UNSIGNED_INT : gl.FLOAT, data, row0 * t.width * 4);
    };
    if (this.splatsDirty) upload(this.splatTex!, this.splatWords, this.splatsDirty, true);
    if (this.shDirty) upload(this.shTex!, this.shFloats, this.shDirty, false);
    if (this.modelsDirty) upload(this.modelTex!, this.modelData, [0, this.modelTex!.width * this.modelTex!.height], false);
    this.splatsDirty = this.shDirty = null;
    this.modelsDirty = false;
  }

  private dataTexture(old: DataTexture | null, data: Uint32Array | Float32Array, format: 'RGBA32UI' | 'RGBA32F'): DataTexture {
    const gl = this.gl;
    if (old) gl.deleteTexture(old.texture);
    const texels = data.length / 4;
    const width = Math.min(this.texWidth, texels);
    const height = Math.ceil(texels / width);
    if (height > this.maxTexture) throw new Error(`the scene needs a ${width}x${height} data texture, more than this GPU allows (${this.maxTexture})`);
    const texture = gl.createTexture()!;
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    const integer = format === 'RGBA32UI';
    gl.texImage2D(gl.TEXTURE_2D, 0, integer ? gl.RGBA32UI : gl.RGBA32F, width, height, 0, integer ? gl.RGBA_INTEGER : gl.RGBA, integer ? gl.UNSIGNED_INT : gl.FLOAT, data);
    return { texture, width, height };
  }

  private bindTexture(unit: number, t: { texture: WebGLTexture }, location: WebGLUniformLocation | null): void {
    const gl = this.gl;
    gl.activeTexture(gl.TEXTURE0 + unit);
    gl.bindTexture(gl.TEXTURE_2D, t.texture);
    gl.uniform1i(location, unit);
  }

  private accumulationFor(width: number, height: number): { texture: WebGLTexture; framebuffer: WebGLFramebuffer; width: number; height: number } {
    const gl = this.gl;
    const a = this.accumulation;
    if (a && a.width === width && a.height === height) return a;
    if (a) {
      gl.deleteTexture(a.texture);
      gl.deleteFramebuffer(a.framebuffer);
    }
    const texture = gl.createTexture()!;
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA16F, width, height);
    const framebuffer = gl.createFramebuffer()!;
    gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, texture, 0);
    const status = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
    if (status !== gl.FRAMEBUFFER_COMPLETE) throw new Error(`the float accumulation target is incomplete (0x${status.toString(16)})`);
    this.accumulation = { texture, framebuffer, width, height };
    return this.accumulation;
  }
}

const glsl = (v: number) => (Number.isInteger(v) ? `${v}.0` : String(v));

function withDefines(source: string, defines: string): string {
  const nl = source.indexOf('\n');
  return `${source.slice(0, nl + 1)}${defines}\n${source.slice(nl + 1)}`;
}

function roundRows(texels: number, width: number): number {
  return Math.ceil(texels / width) * width;
}

function span(a: [number, number] | null, lo: number, hi: number): [number, number] {
  return a ? [Math.min(a[0], lo), Math.max(a[1], hi)] : [lo, hi];
}

function program(gl: WebGL2RenderingContext, label: string, vs: string, fs: string): WebGLProgram {
  const compile = (type: number, src: string) => {
    const s = gl.createShader(type)!;
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(`${label} ${type === gl.VERTEX_SHADER ? 'vertex' : 'fragment'} shader: ${gl.getShaderInfoLog(s)}`);
    return s;
  };
  const p = gl.createProgram()!;
  gl.attachShader(p, compile(gl.VERTEX_SHADER, vs));
  gl.attachShader(p, compile(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(`${label} program: ${gl.getProgramInfoLog(p)}`);
  return p;
}
