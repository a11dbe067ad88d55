/**
 * The WebGL2 renderer's Gaussian store: the Splat structs (gpu-layout.ts, 4 RGBA32UI texels each), the SH
 * floats (RGBA32F) and the model matrices (5 RGBA32F texels: the matrix, then visibility) as data textures,
 * each with its CPU copy. Writes mark a dirty span that flush() uploads before a draw; a texture that must
 * grow is rebuilt from its CPU copy (by 1.5x, so one allocation serves several files); compact() closes
 * released ranges' holes in the CPU copies (render/compaction.ts) and marks everything dirty.
 */
import type { SplatData } from '../../format/splats';
import { compactArrays, type CompactionPlan, type LiveRange } from '../compaction';
import { SPLAT, packSplats } from '../gpu-layout';

/** RGBA32UI texels per Gaussian */
export const SPLAT_TEXELS = SPLAT.size / 16;
/** RGBA32F texels per model: the 4x4 matrix, then [visible, fade, 0, 0] */
export const MODEL_TEXELS = 5;
const GROW = 1.5;

export interface DataTexture {
  texture: WebGLTexture;
  width: number;
  height: number;
}

export class GlSplatStore {
  /** Gaussians stored */
  count = 0;
  /** SH floats stored */
  shCount = 0;
  /** models set (setModel's highest index + 1) */
  modelCount = 0;
  private splatWords = new Uint32Array(0);
  private shFloats = new Float32Array(0);
  private modelData = new Float32Array(0);
  private splatTex: DataTexture | null = null;
  private shTex: DataTexture | null = null;
  private modelTex: DataTexture | null = null;
  private splatsDirty: [number, number] | null = null;
  private shDirty: [number, number] | null = null;
  private modelsDirty = true;

  constructor(
    private readonly gl: WebGL2RenderingContext,
    private readonly texWidth: number,
    private readonly maxTexture: number,
  ) {
    this.reserve(1024, 4);
    this.ensureModels(16);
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

  /** Append one file's Gaussians for `model` (set before); returns where they went. */
  append(s: SplatData, model: number): LiveRange {
    this.reserve(s.count, s.sh.length);
    const range: LiveRange = { start: this.count, count: s.count, shStart: this.shCount, shLength: s.sh.length };
    if (s.count === 0) return range;
    const words = new Uint32Array(this.splatWords.buffer, range.start * SPLAT.size, s.count * (SPLAT.size / 4));
    words.set(new Uint32Array(packSplats(s, model, this.shCount)));
    this.shFloats.set(s.sh, this.shCount);
    this.splatsDirty = span(this.splatsDirty, range.start * SPLAT_TEXELS, (range.start + s.count) * SPLAT_TEXELS);
    if (s.sh.length) this.shDirty = span(this.shDirty, Math.floor(this.shCount / 4), Math.ceil((this.shCount + s.sh.length) / 4));
    this.shCount += s.sh.length;
    this.count += s.count;
    return range;
  }

  setModel(index: number, matrix: ArrayLike<number>, visible: boolean, fade = 1): void {
    this.ensureModels(index + 1);
    this.modelData.set(Array.from(matrix), index * MODEL_TEXELS * 4);
    this.modelData[index * MODEL_TEXELS * 4 + 16] = visible ? 1 : 0;
    this.modelData[index * MODEL_TEXELS * 4 + 17] = fade;
    this.modelCount = Math.max(this.modelCount, index + 1);
    this.modelsDirty = true;
  }

  /** Only model `index`'s opacity scale (a blend step: the sort's inputs are unchanged). */
  setFade(index: number, fade: number): void {
    if (index >= this.modelCount) return;
    this.modelData[index * MODEL_TEXELS * 4 + 17] = fade;
    this.modelsDirty = true;
  }

  /** Every model's matrix (16 floats each) and visibility, as the sort worker takes them. */
  models(): { matrices: Float32Array; visible: Uint8Array } {
    const stride = MODEL_TEXELS * 4;
    return {
      matrices: this.modelData.slice(0, this.modelCount * stride).filter((_, i) => i % stride < 16),
      visible: Uint8Array.from({ length: this.modelCount }, (_, m) => this.modelData[m * stride + 16]),
    };
  }

  /** Apply a compaction plan to the CPU copies; the whole store is re-uploaded by the next flush. */
  compact(plan: CompactionPlan): void {
    compactArrays(this.splatWords, this.shFloats, plan);
    this.count = plan.count;
    this.shCount = plan.shFloats;
    this.splatsDirty = this.count ? [0, this.count * SPLAT_TEXELS] : null;
    this.shDirty = this.shCount ? [0, Math.ceil(this.shCount / 4)] : null;
  }

  /** Upload the dirty spans. */
  flush(): void {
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

  /** Bind the splat, SH and model textures to units 0, 1, 2 and point the samplers at them. */
  bind(splats: WebGLUniformLocation | null, sh: WebGLUniformLocation | null, models: WebGLUniformLocation | null): void {
    bindTexture(this.gl, 0, this.splatTex!, splats);
    bindTexture(this.gl, 1, this.shTex!, sh);
    bindTexture(this.gl, 2, this.modelTex!, models);
  }

  destroy(): void {
    for (const t of [this.splatTex, this.shTex, this.modelTex]) if (t) this.gl.deleteTexture(t.texture);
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
}

export function bindTexture(gl: WebGL2RenderingContext, unit: number, t: { texture: WebGLTexture }, location: WebGLUniformLocation | null): void {
  gl.activeTexture(gl.TEXTURE0 + unit);
  gl.bindTexture(gl.TEXTURE_2D, t.texture);
  gl.uniform1i(location, unit);
}

function roundRows(texels: number, width: number): number {
  return Math.ceil(texels / width) * width;
}

function span(a: [number, number] | null, lo: number, hi: number): [number, number] {
  return a ? [Math.min(a[0], lo), Math.max(a[1], hi)] : [lo, hi];
}
