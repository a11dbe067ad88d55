import { describe, expect, it } from 'vitest';
import { decodeDotSplat } from './dot-splat';
import { FormatError } from './errors';
import { decodePly } from './ply';
import { decodeSplatFile, sniffFormat } from './decode';

const PROPS = ['x', 'y', 'z', 'f_dc_0', 'f_dc_1', 'f_dc_2', 'opacity', 'scale_0', 'scale_1', 'scale_2', 'rot_0', 'rot_1', 'rot_2', 'rot_3'];

function ply(lines: string[], body: Uint8Array = new Uint8Array(0)): Uint8Array {
  const head = new TextEncoder().encode(['ply', ...lines, 'end_header'].join('\n') + '\n');
  const out = new Uint8Array(head.length + body.length);
  out.set(head);
  out.set(body, head.length);
  return out;
}

function minimal(count: number, rows?: number[][], format = 'binary_little_endian 1.0'): Uint8Array {
  const values = rows ?? Array.from({ length: count }, () => [0, 0, 0, 0, 0, 0, 0, -3, -3, -3, 1, 0, 0, 0]);
  return ply([`format ${format}`, `element vertex ${count}`, ...PROPS.map((p) => `property float ${p}`)], new Uint8Array(new Float32Array(values.flat()).buffer));
}

function field(fn: () => unknown): string {
  try {
    fn();
  } catch (err) {
    if (err instanceof FormatError) return err.field;
    throw err;
  }
  return '(decoded)';
}

describe('PLY', () => {
  it('decodes a minimal 3DGS PLY and flips RDF to RUB', () => {
    const s = decodePly(minimal(1, [[1, 2, 3, 0, 0, 0, 0, -3, -3, -3, 1, 0, 0, 0]]));
    expect(Array.from(s.positions)).toEqual([1, -2, -3]);
    expect(s.alphas[0]).toBeCloseTo(0.5, 6);
    expect(s.scales[0]).toBeCloseTo(Math.exp(-3), 6);
  });

  it('reads +/-inf opacity as alpha 1 / 0 but rejects NaN', () => {
    const row = (o: number) => [0, 0, 0, 0, 0, 0, o, -3, -3, -3, 1, 0, 0, 0];
    const s = decodePly(minimal(2, [row(Infinity), row(-Infinity)]));
    expect(s.alphas[0]).toBeCloseTo(1, 6);
    expect(s.alphas[1]).toBeCloseTo(0, 6);
    expect(field(() => decodePly(minimal(2, [row(0), row(NaN)])))).toBe('property.opacity[1]');
  });

  it.each([
    ['bad magic', new TextEncoder().encode('plx\nformat binary_little_endian 1.0\nend_header\n'), 'header.magic'],
    ['no end_header', new TextEncoder().encode('ply\nformat binary_little_endian 1.0\nelement vertex 1\n'), 'header'],
    ['oversized header', new TextEncoder().encode('ply\ncomment ' + 'x'.repeat(70000) + '\nend_header\n'), 'header'],
    ['ascii', minimal(1, undefined, 'ascii 1.0'), 'header.format'],
    ['big endian', minimal(1, undefined, 'binary_big_endian 1.0'), 'header.format'],
    ['truncated body', minimal(5).subarray(0, minimal(5).length - 10), 'body'],
    ['huge count', ply(['format binary_little_endian 1.0', 'element vertex 4000000000', 'property float x']), 'header.element.vertex'],
    ['list property', ply(['format binary_little_endian 1.0', 'element vertex 1', 'property list uchar int vertex_indices']), 'header line 4'],
    ['unknown type', ply(['format binary_little_endian 1.0', 'element vertex 1', 'property float128 x']), 'header.property.x'],
    ['missing y', ply(['format binary_little_endian 1.0', 'element vertex 1', 'property float x'], new Uint8Array(4)), 'property.y'],
    ['NaN x', minimal(2, [[0, 0, 0, 0, 0, 0, 0, -3, -3, -3, 1, 0, 0, 0], [NaN, 0, 0, 0, 0, 0, 0, -3, -3, -3, 1, 0, 0, 0]]), 'property.x[1]'],
    ['Inf scale', minimal(1, [[0, 0, 0, 0, 0, 0, 0, Infinity, -3, -3, 1, 0, 0, 0]]), 'property.scale_0[0]'],
  ])('%s names the field', (_n, data, want) => {
    expect(field(() => decodePly(data))).toBe(want);
  });
});

describe('.splat', () => {
  it('rejects sizes that are not whole records and NaN values', () => {
    expect(field(() => decodeDotSplat(new Uint8Array(33)))).toBe('size');
    const bad = new Uint8Array(64);
    new DataView(bad.buffer).setFloat32(32 + 12, NaN, true);
    expect(field(() => decodeDotSplat(bad))).toBe('scale[1]');
  });

  it('decodes all-128 rotation bytes as the identity', () => {
    const rec = new Uint8Array(32);
    rec.fill(128, 28, 32);
    expect(Array.from(decodeDotSplat(rec).rotations).map((v) => v + 0)).toEqual([0, 0, 0, 1]); // -0 from the y/z flip
  });
});

describe('sniffing', () => {
  it('picks formats from magic bytes and the .splat extension', async () => {
    expect(sniffFormat(minimal(1))).toBe('ply');
    expect(sniffFormat(new Uint8Array(32), 'scene.splat?v=2')).toBe('splat');
    await expect(decodeSplatFile(new TextEncoder().encode('hello'), 'a.txt')).rejects.toThrow(FormatError);
  });
});
