/**
 * The scene's Gaussians on the GPU: one storage buffer of Splat structs for every layer and object
 * (so one sort covers them all), one of SH coefficients, and one of Model structs (a matrix and a
 * visibility flag per layer / object). Uploading a file appends a range; moving or hiding a model
 * rewrites its 80 bytes, never the splats. Buffers grow by copying on the GPU. Releasing a range
 * (a file the scene no longer shows) leaves a hole that `compact()` closes, moving the live ranges
 * down on the GPU (compact/compact.ts) and updating the returned ranges in place. Owns its buffers:
 * call destroy().
 */
import { CompactPass } from './compact/compact';
import { applyToRanges, planCompaction, type LiveRange } from './compaction';
import { MODEL, SPLAT, packModel, packSplats, type SplatArrays } from './gpu-layout';

/** Where a file's Gaussians are; compaction moves `start` (the object is the one append returned). */
export interface SplatRange {
  start: number;
  count: number;
}

export interface SplatUpload extends SplatArrays {
  /** [N * K * 3] higher SH coefficients (SplatData.sh) */
  sh: Float32Array;
}

const GROW = 1.5;
const MIN_SPLATS = 1024;
const MIN_MODELS = 16;

export class SplatStore {
  splats: GPUBuffer;
  sh: GPUBuffer;
  models: GPUBuffer;
  /** Gaussians uploaded so far (the preprocess pass's thread count) */
  count = 0;
  /** bumped whenever a buffer is replaced, so bind groups can be rebuilt */
  generation = 0;
  private shFloats = 0;
  private splatCapacity: number;
  private shCapacity: number;
  private modelCapacity: number;
  private readonly modelBytes = new ArrayBuffer(MODEL.size);
  private readonly live = new Set<LiveRange>();
  private released = 0;
  private compactPass: CompactPass | null = null;

  constructor(
    private readonly device: GPUDevice,
    private readonly maxBufferBytes: number,
    expectedSplats = 0,
    expectedShFloats = 0,
  ) {
    this.splatCapacity = Math.max(MIN_SPLATS, expectedSplats);
    this.shCapacity = Math.max(4, expectedShFloats);
    this.modelCapacity = MIN_MODELS;
    this.splats = this.buffer('splats', this.splatCapacity * SPLAT.size);
    this.sh = this.buffer('sh', this.shCapacity * 4);
    this.models = this.buffer('models', this.modelCapacity * MODEL.size);
  }

  get capacity(): number {
    return this.splatCapacity;
  }

  /** Make room for `splats` more Gaussians and `shFloats` more SH floats (fewer, larger copies when known ahead). */
  reserve(splats: number, shFloats: number): void {
    const needSplats = this.count + splats;
    if (needSplats > this.splatCapacity) {
      const cap = Math.max(needSplats, Math.ceil(this.splatCapacity * GROW));
      this.splats = this.grow(this.splats, 'splats', this.count * SPLAT.size, this.clampBytes(cap * SPLAT.size, needSplats * SPLAT.size, 'splats'));
      this.splatCapacity = this.splats.size / SPLAT.size;
    }
    const needSh = this.shFloats + shFloats;
    if (needSh > this.shCapacity) {
      const cap = Math.max(needSh, Math.ceil(this.shCapacity * GROW));
      this.sh = this.grow(this.sh, 'sh', this.shFloats * 4, this.clampBytes(cap * 4, needSh * 4, 'SH coefficients'));
      this.shCapacity = this.sh.size / 4;
    }
  }

  /** Append one file's Gaussians for model `model`; they render from the next frame on. */
  append(s: SplatUpload, model: number): SplatRange {
    if (model >= this.modelCapacity) throw new Error(`model ${model} was not set before its splats`);
    this.reserve(s.count, s.sh.length);
    const range: LiveRange = { start: this.count, count: s.count, shStart: this.shFloats, shLength: s.sh.length };
    this.live.add(range);
    if (s.count === 0) return range;
    const shBase = this.shFloats;
    this.device.queue.writeBuffer(this.splats, range.start * SPLAT.size, packSplats(s, model, shBase));
    if (s.sh.length > 0) this.device.queue.writeBuffer(this.sh, shBase * 4, s.sh as Float32Array<ArrayBuffer>);
    this.shFloats += s.sh.length;
    this.count += s.count;
    return range;
  }

  /** Splats held for ranges since released (reclaimed by the next compact()). */
  get releasedSplats(): number {
    return this.released;
  }

  /** The range's Gaussians are no longer drawn (their model must be hidden already); compact() reclaims them. */
  release(range: SplatRange): void {
    const r = range as LiveRange;
    if (!this.live.delete(r)) return;
    this.released += r.count;
  }

  /**
   * Move the live ranges down over the released ones (new buffers, filled on the GPU; the old ones are
   * destroyed once the queued copy ran). Returns the splats reclaimed; bumps `generation`.
   */
  compact(): number {
    if (this.released === 0) return 0;
    const plan = planCompaction([...this.live]);
    const splats = this.buffer('splats', this.splatCapacity * SPLAT.size);
    const sh = this.buffer('sh', this.shCapacity * 4);
    this.compactPass ??= new CompactPass(this.device);
    const encoder = this.device.createCommandEncoder({ label: 'splat-store compact' });
    const temporary = this.compactPass.encode(encoder, plan, this.splats, splats, this.sh, sh);
    this.device.queue.submit([encoder.finish()]);
    for (const b of [this.splats, this.sh, ...temporary]) b.destroy(); // after the queued work
    this.splats = splats;
    this.sh = sh;
    applyToRanges([...this.live], plan);
    const reclaimed = this.count - plan.count;
    this.count = plan.count;
    this.shFloats = plan.shFloats;
    this.released = 0;
    this.generation++;
    return reclaimed;
  }

  /** Set (or add) model `index`: model -> world matrix (column-major 16) and visibility. */
  setModel(index: number, matrix: ArrayLike<number>, visible: boolean, fade = 1): void {
    if (index >= this.modelCapacity) {
      const cap = Math.max(index + 1, this.modelCapacity * 2);
      this.models = this.grow(this.models, 'models', this.modelCapacity * MODEL.size, cap * MODEL.size);
      this.modelCapacity = cap;
    }
    this.device.queue.writeBuffer(this.models, index * MODEL.size, packModel(matrix, visible, this.modelBytes, 0, fade));
  }

  /** Only model `index`'s opacity scale (a level-of-detail blend step). */
  setFade(index: number, fade: number): void {
    if (index >= this.modelCapacity) return;
    this.device.queue.writeBuffer(this.models, index * MODEL.size + MODEL.offsets.fade, new Float32Array([fade]));
  }

  destroy(): void {
    this.splats.destroy();
    this.sh.destroy();
    this.models.destroy();
  }

  private clampBytes(wanted: number, needed: number, what: string): number {
    if (needed > this.maxBufferBytes) {
      throw new Error(`the scene needs ${(needed / 2 ** 20).toFixed(0)} MiB of ${what}, more than this GPU allows in one buffer (${(this.maxBufferBytes / 2 ** 20).toFixed(0)} MiB)`);
    }
    return Math.min(wanted, Math.floor(this.maxBufferBytes / 16) * 16);
  }

  private buffer(label: string, size: number): GPUBuffer {
    return this.device.createBuffer({
      label: `splat-store ${label}`,
      size: Math.ceil(size / 16) * 16,
      usage: GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_DST | GPUBufferUsage.COPY_SRC,
    });
  }

  private grow(old: GPUBuffer, label: string, usedBytes: number, size: number): GPUBuffer {
    const next = this.buffer(label, size);
    if (usedBytes > 0) {
      const encoder = this.device.createCommandEncoder({ label: `splat-store grow ${label}` });
      encoder.copyBufferToBuffer(old, 0, next, 0, Math.ceil(usedBytes / 4) * 4);
      this.device.queue.submit([encoder.finish()]);
    }
    old.destroy(); // destroyed after the queued copy completes
    this.generation++;
    return next;
  }
}
