import { describe, expect, it } from 'vitest';
import drawSource from './draw/splat-draw.wgsl?raw';
import { ANTIALIASED_BIT, CAMERA, MODEL, MODEL_INDEX_BITS, NO_SH, PROJECTED, SPLAT, WGSL_STRUCTS, packCamera, packModel, packSplats, structLayout } from './gpu-layout';
import preprocessSource from './preprocess/preprocess.wgsl?raw';

const table = (l: typeof CAMERA) => l.fields.map((f) => [f.name, f.offset]);

describe('GPU struct layouts (WGSL alignment rules)', () => {
  it('Camera', () => {
    expect(table(CAMERA)).toEqual([['view', 0], ['position', 64], ['focal', 76], ['viewport', 80], ['near', 88], ['splatCount', 92]]);
    expect(CAMERA.size).toBe(96);
  });
  it('Splat', () => {
    expect(table(SPLAT)).toEqual([['position', 0], ['model', 12], ['scale', 16], ['opacity', 28], ['rotation', 32], ['color', 48], ['shBase', 60]]);
    expect(SPLAT.size).toBe(64);
  });
  it('Model: padded to its 16-byte alignment', () => {
    expect(table(MODEL)).toEqual([['matrix', 0], ['visible', 64], ['fade', 68]]);
    expect(MODEL.size).toBe(80);
  });
  it('Projected', () => {
    expect(table(PROJECTED)).toEqual([['mean', 0], ['extent', 8], ['conic', 16], ['opacity', 28], ['color', 32], ['splat', 44]]);
    expect(PROJECTED.size).toBe(48);
  });
  it('aligns a vec3 after a scalar to 16 and rounds the size up to the largest alignment', () => {
    const l = structLayout('T', [['a', 'f32'], ['b', 'vec3f'], ['c', 'vec2f']]);
    expect(table(l)).toEqual([['a', 0], ['b', 16], ['c', 32]]);
    expect(l.size).toBe(48);
  });
  it('the shaders declare no struct of their own that the tables own', () => {
    for (const src of [preprocessSource, drawSource]) expect(src).not.toMatch(/struct (Camera|Splat|Model|Projected)\b/);
    expect(WGSL_STRUCTS).toContain('struct Splat {\n  position: vec3f,\n  model: u32,');
  });
});

describe('packers', () => {
  it('packCamera writes every field at its offset', () => {
    const view = Array.from({ length: 16 }, (_, i) => i + 1);
    const buf = packCamera({ view, position: [7, 8, 9], focal: 123.5, viewport: [256, 192], near: 0.05, splatCount: 4242 });
    const f = new Float32Array(buf);
    const u = new Uint32Array(buf);
    expect(Array.from(f.slice(0, 16))).toEqual(view);
    expect(Array.from(f.slice(16, 19))).toEqual([7, 8, 9]);
    expect(f[19]).toBe(123.5);
    expect(Array.from(f.slice(20, 22))).toEqual([256, 192]);
    expect(f[22]).toBeCloseTo(0.05);
    expect(u[23]).toBe(4242);
  });

  it('packModel writes the matrix and the visibility flag', () => {
    const buf = new ArrayBuffer(MODEL.size * 2);
    packModel(Array.from({ length: 16 }, (_, i) => i), true, buf, MODEL.size);
    const u = new Uint32Array(buf);
    const f = new Float32Array(buf);
    expect(f[MODEL.size / 4 + 5]).toBe(5);
    expect(u[(MODEL.size + MODEL.offsets.visible) / 4]).toBe(1);
    expect(u[MODEL.offsets.visible / 4]).toBe(0);
    expect(f[(MODEL.size + MODEL.offsets.fade) / 4]).toBe(1); // as stored unless blending
    packModel(new Float32Array(16), true, buf, 0, 0.25);
    expect(f[MODEL.offsets.fade / 4]).toBe(0.25);
  });

  it('packSplats interleaves parallel arrays into Splat structs with model, degree and SH base', () => {
    const s = {
      count: 2,
      shDegree: 1,
      positions: Float32Array.of(1, 2, 3, 4, 5, 6),
      scales: Float32Array.of(0.1, 0.2, 0.3, 0.4, 0.5, 0.6),
      rotations: Float32Array.of(0, 0, 0, 1, 0.5, 0.5, 0.5, 0.5),
      colors: Float32Array.of(0.9, 0.8, 0.7, 0.1, 0.2, 0.3),
      alphas: Float32Array.of(0.25, 0.75),
    };
    const buf = packSplats(s, 5, 100);
    const f = new Float32Array(buf);
    const u = new Uint32Array(buf);
    const at = (i: number, field: string) => (i * SPLAT.size + SPLAT.offsets[field]) / 4;
    expect(Array.from(f.slice(at(1, 'position'), at(1, 'position') + 3))).toEqual([4, 5, 6]);
    expect(u[at(1, 'model')]).toBe(5 | (1 << MODEL_INDEX_BITS));
    expect(f[at(1, 'scale') + 2]).toBeCloseTo(0.6);
    expect(f[at(0, 'opacity')]).toBe(0.25);
    expect(Array.from(f.slice(at(1, 'rotation'), at(1, 'rotation') + 4))).toEqual([0.5, 0.5, 0.5, 0.5]);
    expect(f[at(1, 'color')]).toBeCloseTo(0.1);
    expect(u[at(0, 'shBase')]).toBe(100);
    expect(u[at(1, 'shBase')]).toBe(109); // 3 coefficients x 3 channels per Gaussian
    const none = new Uint32Array(packSplats({ ...s, shDegree: 0, antialiased: true }, 0, 0));
    expect(none[at(1, 'shBase')]).toBe(NO_SH);
    expect(none[at(1, 'model')]).toBe((1 << ANTIALIASED_BIT) >>> 0);
  });
});
