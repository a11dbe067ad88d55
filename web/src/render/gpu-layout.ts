/**
 * GPU struct layouts: one table per struct, the single source of truth. Byte offsets follow the WGSL
 * alignment rules (WGSL spec "Alignment and Size"), the WGSL `struct` declarations are generated from
 * the same tables (so the shaders cannot drift from the packers), and the pack functions write through
 * the offsets. gpu-layout.test.ts pins the offsets byte by byte.
 *
 * Layouts (bytes):
 *
 *   Camera   (uniform, group 0)                 Splat     (storage, group 1, one per Gaussian)
 *     0  view      mat4x4f world -> camera        0  position  vec3f   model-space metres
 *    64  position  vec3f   camera centre, world  12  model     u32     index into Model[] | sh degree << 24
 *    76  focal     f32     pixels                16  scale     vec3f   linear standard deviations
 *    80  viewport  vec2f   pixels (w, h)         28  opacity   f32
 *    88  near      f32     metres                32  rotation  vec4f   quaternion xyzw
 *    92  splatCount u32                          48  color     vec3f   0.5 + C0 f_dc
 *    96  (size)                                  60  shBase    u32     first SH float in SH[] (0xffffffff: none)
 *                                                64  (size)
 *   Model    (storage, group 1, one per layer / object)
 *     0  matrix    mat4x4f model -> world (rotation * uniform scale, translation)
 *    64  visible   u32     0 hides every Gaussian of this model
 *    68  fade      f32     scales its Gaussians' opacity (level-of-detail blends; 1 = as stored)
 *    72  (pad)     -> size 80 (struct align 16)
 *
 *   Projected (storage, written by preprocess, read by draw; one per visible Gaussian, compacted)
 *     0  mean      vec2f   image pixels (pixel centres at +0.5)
 *     8  extent    vec2f   half box in whole pixels around floor(mean) (the reference's 3-sigma box)
 *    16  conic     vec3f   inverse 2D covariance (a, b, c)
 *    28  opacity   f32
 *    32  color     vec3f   rgb (>= 0)
 *    44  splat     u32     index of the Gaussian in Splat[] (picking, tests)
 *    48  (size)
 */
import type { SplatData } from '../format/splats';

export type WgslType = 'f32' | 'u32' | 'vec2f' | 'vec3f' | 'vec4f' | 'mat4x4f';

const TYPE_INFO: Record<WgslType, { size: number; align: number; floats: number }> = {
  f32: { size: 4, align: 4, floats: 1 },
  u32: { size: 4, align: 4, floats: 1 },
  vec2f: { size: 8, align: 8, floats: 2 },
  vec3f: { size: 12, align: 16, floats: 3 },
  vec4f: { size: 16, align: 16, floats: 4 },
  mat4x4f: { size: 64, align: 16, floats: 16 },
};

export interface FieldLayout {
  name: string;
  type: WgslType;
  offset: number;
}

export interface StructLayout {
  name: string;
  fields: FieldLayout[];
  /** byte size including the trailing padding (the array stride in a storage buffer) */
  size: number;
  align: number;
  offsets: Record<string, number>;
}

const roundUp = (v: number, a: number) => Math.ceil(v / a) * a;

/** Lay out fields in declaration order by the WGSL rules (offset aligned to the member's alignment). */
export function structLayout(name: string, fields: [string, WgslType][]): StructLayout {
  let offset = 0;
  let align = 1;
  const out: FieldLayout[] = [];
  for (const [field, type] of fields) {
    const info = TYPE_INFO[type];
    offset = roundUp(offset, info.align);
    out.push({ name: field, type, offset });
    offset += info.size;
    align = Math.max(align, info.align);
  }
  return { name, fields: out, size: roundUp(offset, align), align, offsets: Object.fromEntries(out.map((f) => [f.name, f.offset])) };
}

/** The WGSL declaration of a layout (prepended to every shader that uses it). */
export function wgslStruct(layout: StructLayout): string {
  return `struct ${layout.name} {\n${layout.fields.map((f) => `  ${f.name}: ${f.type},`).join('\n')}\n};\n`;
}

export const CAMERA = structLayout('Camera', [
  ['view', 'mat4x4f'], ['position', 'vec3f'], ['focal', 'f32'], ['viewport', 'vec2f'], ['near', 'f32'], ['splatCount', 'u32'],
]);
export const SPLAT = structLayout('Splat', [
  ['position', 'vec3f'], ['model', 'u32'], ['scale', 'vec3f'], ['opacity', 'f32'], ['rotation', 'vec4f'], ['color', 'vec3f'], ['shBase', 'u32'],
]);
export const MODEL = structLayout('Model', [['matrix', 'mat4x4f'], ['visible', 'u32'], ['fade', 'f32']]);
export const PROJECTED = structLayout('Projected', [
  ['mean', 'vec2f'], ['extent', 'vec2f'], ['conic', 'vec3f'], ['opacity', 'f32'], ['color', 'vec3f'], ['splat', 'u32'],
]);

/** Every struct the shaders share, in WGSL. */
export const WGSL_STRUCTS = [CAMERA, SPLAT, MODEL, PROJECTED].map(wgslStruct).join('\n');

export const NO_SH = 0xffffffff;
/** Splat.model bit fields (the shaders get them as overrides) */
export const MODEL_INDEX_BITS = 24;
export const MAX_MODELS = 1 << MODEL_INDEX_BITS;
export const SH_DEGREE_SHIFT = MODEL_INDEX_BITS;
export const ANTIALIASED_BIT = SH_DEGREE_SHIFT + 2;

// --- packers: write values through the offsets (f32 and u32 share one buffer through two views) ---

interface Views {
  f32: Float32Array;
  u32: Uint32Array;
}

function views(buffer: ArrayBuffer): Views {
  return { f32: new Float32Array(buffer), u32: new Uint32Array(buffer) };
}

function put(v: Views, base: number, layout: StructLayout, field: string, value: number | ArrayLike<number>): void {
  const f = layout.fields.find((x) => x.name === field);
  if (!f) throw new Error(`${layout.name} has no field ${field}`);
  const at = (base + f.offset) / 4;
  if (typeof value === 'number') {
    if (f.type === 'u32') v.u32[at] = value;
    else v.f32[at] = value;
    return;
  }
  const n = TYPE_INFO[f.type].floats;
  if (value.length !== n) throw new Error(`${layout.name}.${field} takes ${n} values, got ${value.length}`);
  for (let i = 0; i < n; i++) v.f32[at + i] = value[i];
}

export interface CameraUniform {
  view: ArrayLike<number>; // column-major 16
  position: ArrayLike<number>;
  focal: number;
  viewport: [number, number];
  near: number;
  splatCount: number;
}

export function packCamera(c: CameraUniform, out = new ArrayBuffer(CAMERA.size)): ArrayBuffer {
  const v = views(out);
  put(v, 0, CAMERA, 'view', c.view);
  put(v, 0, CAMERA, 'position', c.position);
  put(v, 0, CAMERA, 'focal', c.focal);
  put(v, 0, CAMERA, 'viewport', c.viewport);
  put(v, 0, CAMERA, 'near', c.near);
  put(v, 0, CAMERA, 'splatCount', c.splatCount);
  return out;
}

/** `fade` (0..1) scales every Gaussian's opacity of the model: level-of-detail blends (scene/lod-stream.ts) */
export function packModel(matrix: ArrayLike<number>, visible: boolean, out = new ArrayBuffer(MODEL.size), base = 0, fade = 1): ArrayBuffer {
  const v = views(out);
  put(v, base, MODEL, 'matrix', matrix);
  put(v, base, MODEL, 'visible', visible ? 1 : 0);
  put(v, base, MODEL, 'fade', fade);
  return out;
}

/** The splat fields packSplats reads: SplatData's parallel arrays (SH coefficients go to their own
 * buffer); ``antialiased``: opacity is compensated for the LOW_PASS px^2 low-pass (SPZ flag 0x1). */
export type SplatArrays = Omit<SplatData, 'sh' | 'antialiased'> & { antialiased?: boolean };

/**
 * Pack `s` into Splat structs for model `model`; Gaussian i's SH coefficients start at float
 * `shBase + i * shStride` of the SH buffer (shStride = 3 * restCount; NO_SH when degree 0).
 * Written with fixed float indices: this runs on up to millions of Gaussians per file.
 */
export function packSplats(s: SplatArrays, model: number, shBase: number, out = new ArrayBuffer(s.count * SPLAT.size)): ArrayBuffer {
  if (model >= MAX_MODELS) throw new Error(`model index ${model} exceeds ${MAX_MODELS - 1}`);
  const f32 = new Float32Array(out);
  const u32 = new Uint32Array(out);
  const stride = SPLAT.size / 4;
  const o = SPLAT.offsets;
  const [pos, mdl, scl, opa, rot, col, shb] = [o.position, o.model, o.scale, o.opacity, o.rotation, o.color, o.shBase].map((x) => x / 4);
  const shStride = 3 * ((s.shDegree + 1) * (s.shDegree + 1) - 1);
  const tag = (model | (s.shDegree << SH_DEGREE_SHIFT) | (s.antialiased ? 1 << ANTIALIASED_BIT : 0)) >>> 0;
  for (let i = 0; i < s.count; i++) {
    const b = i * stride;
    f32[b + pos] = s.positions[i * 3];
    f32[b + pos + 1] = s.positions[i * 3 + 1];
    f32[b + pos + 2] = s.positions[i * 3 + 2];
    u32[b + mdl] = tag;
    f32[b + scl] = s.scales[i * 3];
    f32[b + scl + 1] = s.scales[i * 3 + 1];
    f32[b + scl + 2] = s.scales[i * 3 + 2];
    f32[b + opa] = s.alphas[i];
    f32[b + rot] = s.rotations[i * 4];
    f32[b + rot + 1] = s.rotations[i * 4 + 1];
    f32[b + rot + 2] = s.rotations[i * 4 + 2];
    f32[b + rot + 3] = s.rotations[i * 4 + 3];
    f32[b + col] = s.colors[i * 3];
    f32[b + col + 1] = s.colors[i * 3 + 1];
    f32[b + col + 2] = s.colors[i * 3 + 2];
    u32[b + shb] = shStride === 0 ? NO_SH : shBase + i * shStride;
  }
  return out;
}
