/**
 * antimatter15 `.splat` -> SplatData: 32 bytes per splat, no header
 * (SPEC.md ".splat"). The file's frame is RDF like PLY's; the result is RUB.
 */
import { FormatError } from './errors';
import { allocSplats, flipYZ, type SplatData } from './splats';

export const RECORD_BYTES = 32;
export const DEFAULT_MAX_POINTS = 1 << 26;

export function decodeDotSplat(data: Uint8Array, maxPoints = DEFAULT_MAX_POINTS): SplatData {
  if (data.length % RECORD_BYTES !== 0) throw new FormatError('splat', 'size', `${data.length} bytes is not a multiple of ${RECORD_BYTES}`);
  const count = data.length / RECORD_BYTES;
  if (count > maxPoints) throw new FormatError('splat', 'size', `${count} splats exceeds the limit of ${maxPoints}`);
  const view = new DataView(data.buffer, data.byteOffset, data.byteLength);
  const s = allocSplats(count, 0);
  for (let i = 0; i < count; i++) {
    const o = i * RECORD_BYTES;
    for (let c = 0; c < 3; c++) {
      const p = view.getFloat32(o + c * 4, true);
      const sc = view.getFloat32(o + 12 + c * 4, true);
      if (!Number.isFinite(p)) throw new FormatError('splat', `position[${i}]`, 'value is NaN or infinite');
      if (!Number.isFinite(sc)) throw new FormatError('splat', `scale[${i}]`, 'value is NaN or infinite');
      s.positions[i * 3 + c] = p;
      s.scales[i * 3 + c] = Math.abs(sc);
      s.colors[i * 3 + c] = data[o + 24 + c] / 255;
    }
    s.alphas[i] = data[o + 27] / 255;
    const w = data[o + 28] - 128;
    const x = data[o + 29] - 128;
    const y = data[o + 30] - 128;
    const z = data[o + 31] - 128;
    const norm = Math.hypot(x, y, z, w);
    if (norm > 0) s.rotations.set([x / norm, y / norm, z / norm, w / norm], i * 4);
    else s.rotations.set([0, 0, 0, 1], i * 4); // all-128 bytes: identity
  }
  return flipYZ(s);
}
